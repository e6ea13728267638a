# RecurrentPPO (sb3_contrib.RecurrentPPO, the RL Zoo's "ppo_lstm") on ComanRun-v0 (RL Zoo hyperparameter format:
# one entry per env id and action mode, "<env id>-<mode>"). Read by baselines.rl.hyperparams / train.rl. Keys
# besides n_envs, n_timesteps, policy, normalize and policy_kwargs go to sb3_contrib.RecurrentPPO(...).
# "lin_<x>" = linear schedule from x to 0.
# The PPO entries (ppo.yml) with an LSTM of 64 units in front of the actor and the critic (enable_critic_lstm), so
# that the agent can integrate the command and the gait over time instead of seeing one step. One update sees
# 2 x 1024 steps = 102 simulated s; minibatches of 128 steps are cut into sequences at episode starts.

ComanRun-v0-speed:
  n_envs: 2
  n_timesteps: !!float 5e5
  policy: 'MlpLstmPolicy'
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
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=False, activation_fn=nn.Tanh, lstm_hidden_size=64, enable_critic_lstm=True, net_arch=dict(pi=[128], vf=[128]))"

ComanRun-v0-params:
  n_envs: 2
  n_timesteps: !!float 5e5
  policy: 'MlpLstmPolicy'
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
  policy_kwargs: "dict(log_std_init=-1.5, ortho_init=False, activation_fn=nn.Tanh, lstm_hidden_size=64, enable_critic_lstm=True, net_arch=dict(pi=[128], vf=[128]))"

# The benchmark entries: the PPO ones (ppo.yml) with an LSTM of 64 units in front of actor and critic instead of a
# frame history.

ComanRun-v0-speed_residual:
  n_envs: 2
  n_timesteps: !!float 2.8e5
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.92
  learning_rate: !!float 5e-5
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.58
  max_grad_norm: 0.8
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, enable_critic_lstm=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"

ComanRun-v0-params_residual:
  n_envs: 2
  n_timesteps: !!float 2.8e5
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.92
  learning_rate: !!float 5e-5
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.58
  max_grad_norm: 0.8
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, enable_critic_lstm=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
