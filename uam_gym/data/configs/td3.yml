# TD3 hyperparameters in rl-zoo3's format (see ppo.yml).
uam_gym/UAMResidual-v0:
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    scenario: randomized

uam_gym/UAMGains-v0:
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    scenario: randomized
