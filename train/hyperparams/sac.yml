# SAC on ComanRun-v0 (RL Zoo hyperparameter format: one entry per env id and action mode, "<env id>-<mode>").
# Read by baselines.rl.hyperparams / train.rl. Keys besides n_envs, n_timesteps, policy, normalize and
# policy_kwargs go to stable_baselines3.SAC(...).
# One agent step = control_dt = 0.05 s simulated, so 5e5 steps = 25 000 simulated seconds. The replay buffer of
# 300 000 steps = 15 000 simulated seconds (~214 episodes of 70 s). Observations are normalised (their scales mix
# rad, rad/s, N and activations); rewards are not (SAC is insensitive to their scale given ent_coef='auto').
# Networks [128, 128]: on the 2-core CPU machine a [256, 256] gradient step took 36 ms vs 7.5 ms (1 torch thread),
# which would make SAC 4x slower than the simulation it learns from.
# log_std_init: SB3's SAC uses it only with gSDE; train.rl applies it to residual agents (baselines.rl.agents.zero_action_head:
# the log-sigma layer starts at this constant), non-residual SAC starts from SB3's own initialisation.

ComanRun-v0-speed:
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  learning_starts: 10000   # 500 simulated s of random actions (about 7 episodes)
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[128, 128])"

ComanRun-v0-params:
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[128, 128])"

# The benchmark entries (residual modes, 0.25 s steps, TrainingReward, agent from the 6th strike): the RL Zoo's
# gSDE MuJoCo/PyBullet locomotion SAC (use_sde, low log_std_init, train_freq = gradient_steps = 8, gamma 0.98,
# tau 0.02) with ReLU [256, 256] and learning rate 7e-5. Observations normalised, rewards not.
# Replay buffer 280 000 steps = the whole 7e4 simulated s budget.

ComanRun-v0-speed_residual:
  n_envs: 1
  n_timesteps: !!float 2.8e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 7e-5
  buffer_size: 280000
  learning_starts: 2000            # 500 simulated s of zero-mean gSDE exploration around the law
  batch_size: 256
  tau: 0.02
  gamma: 0.98
  train_freq: 8
  gradient_steps: 8
  ent_coef: 'auto'
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true          # warm-up acts with the (zero-mean) policy, not uniform random actions
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256])"

ComanRun-v0-params_residual:
  n_envs: 1
  n_timesteps: !!float 2.8e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 7e-5
  buffer_size: 280000
  learning_starts: 2000            # 500 simulated s of zero-mean gSDE exploration around the law
  batch_size: 256
  tau: 0.02
  gamma: 0.98
  train_freq: 8
  gradient_steps: 8
  ent_coef: 'auto'
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true          # warm-up acts with the (zero-mean) policy, not uniform random actions
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256])"
