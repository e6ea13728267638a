# PPO on ComanRun-v0 (RL Zoo hyperparameter format: one entry per env id and action mode, "<env id>-<mode>").
# Read by baselines.rl.hyperparams / train.rl. Keys besides n_envs, n_timesteps, policy, normalize and
# policy_kwargs go to stable_baselines3.PPO(...). "lin_<x>" = linear schedule from x to 0.
# normalize / policy_kwargs strings are RL Zoo Python, parsed (never eval'd) by baselines.rl.hyperparams.literal_python.
# Actions are rescaled to [-1, 1] (gymnasium RescaleAction): speed mode maps [1.0, 2.0] m/s, params mode the 8 law
# values' boxes. One agent step = control_dt = 0.05 s simulated, so 5e5 steps = 25 000 simulated seconds
# (about 1 h wall with 2 SubprocVecEnv workers at paper fidelity on a 2-core machine).
# log_std_init = -1.0 -> initial exploration std 0.37 in [-1, 1] units (about ±0.18 m/s in speed mode).

ComanRun-v0-speed:
  n_envs: 2
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024            # per env: 2 x 1024 steps = 102 simulated s per update
  batch_size: 128
  n_epochs: 10
  gamma: 0.99              # horizon ~100 steps = 5 s
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=False, activation_fn=nn.Tanh, net_arch=dict(pi=[128, 128], vf=[128, 128]))"

ComanRun-v0-params:
  n_envs: 2
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # 8 absolute parameters: start with less exploration noise than speed mode (std 0.22 of each half-range)
  policy_kwargs: "dict(log_std_init=-1.5, ortho_init=False, activation_fn=nn.Tanh, net_arch=dict(pi=[128, 128], vf=[128, 128]))"

# The benchmark entries (residual modes, 0.25 s steps, TrainingReward, agent from the 6th strike): the RL Zoo's tuned
# MuJoCo locomotion PPO (HalfCheetah-v3: lr 2e-5, n_epochs 20, clip 0.1, gae 0.92, ReLU [256, 256], log_std_init -2)
# with a 4-observation frame history (VecFrameStack), observations normalised, rewards NOT normalised.
# One agent step = 0.25 s simulated: 2 envs x 512 steps = 256 simulated s per update; gamma 0.98 -> ~12 s horizon.

ComanRun-v0-speed_residual:
  n_envs: 2
  n_timesteps: !!float 2.8e5       # 7e4 simulated s; train.rl --budget-sim-s is the benchmark's budget
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  frame_stack: 4
  n_steps: 512
  batch_size: 64
  n_epochs: 20
  gamma: 0.98
  gae_lambda: 0.92
  learning_rate: !!float 5e-5
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.58
  max_grad_norm: 0.8
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256]))"

ComanRun-v0-params_residual:
  n_envs: 2
  n_timesteps: !!float 2.8e5       # 7e4 simulated s; train.rl --budget-sim-s is the benchmark's budget
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  frame_stack: 4
  n_steps: 512
  batch_size: 64
  n_epochs: 20
  gamma: 0.98
  gae_lambda: 0.92
  learning_rate: !!float 5e-5
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.58
  max_grad_norm: 0.8
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
