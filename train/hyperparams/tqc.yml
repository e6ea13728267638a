# TQC (sb3_contrib.TQC) on ComanRun-v0 (RL Zoo hyperparameter format: one entry per env id and action mode,
# "<env id>-<mode>"). Read by baselines.rl.hyperparams / train.rl. Keys besides n_envs, n_timesteps, policy,
# normalize and policy_kwargs go to sb3_contrib.TQC(...).
# The SAC entries (sac.yml) with TQC's distributional critics: n_critics x n_quantiles quantiles of the return, the
# top_quantiles_to_drop_per_net largest of each critic dropped against over-estimation (the RL Zoo's defaults for
# MuJoCo locomotion). Networks [128, 128] for the same CPU-cost reason as SAC; log_std_init as in sac.yml (used by
# residual agents only, baselines.rl.agents.zero_action_head).

ComanRun-v0-speed:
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
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[128, 128], n_critics=2, n_quantiles=25)"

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
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[128, 128], n_critics=2, n_quantiles=25)"

# The benchmark entries (residual modes, 0.25 s steps, TrainingReward, agent from the 6th strike): the RL Zoo's
# gSDE MuJoCo/PyBullet locomotion TQC (sb3-contrib; the Zoo's TQC drops 2 of 25 quantiles per critic) (use_sde, low log_std_init, train_freq = gradient_steps = 8, gamma 0.98,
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
  top_quantiles_to_drop_per_net: 2
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true          # warm-up acts with the (zero-mean) policy, not uniform random actions
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256], n_critics=2, n_quantiles=25)"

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
  top_quantiles_to_drop_per_net: 2
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true          # warm-up acts with the (zero-mean) policy, not uniform random actions
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256], n_critics=2, n_quantiles=25)"
