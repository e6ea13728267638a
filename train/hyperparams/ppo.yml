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
