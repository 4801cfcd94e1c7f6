# SAC on the hardware levels: sac.yml with ppo_suite.yml's termination penalty and gain range
# (the reasons are there).
uam_gym/UAMResidual-v0:
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-3)"
  env_kwargs:
    scenario: realistic
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.01, termination: 2000.0}

uam_gym/UAMGains-v0:
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-3)"
  env_kwargs:
    scenario: realistic
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.0005, termination: 2000.0}
    gain_range: [[0.3, 1.25], [0.3, 1.25], [0.003, 3.0]]
