# PPO hyperparameters in rl-zoo3's format (one entry per environment id). Used by
#   uam-gym train --env residual --algo ppo ...
#   python -m rl_zoo3.train --algo ppo --env uam_gym/UAMResidual-v0 --gym-packages uam_gym \
#       --conf-file baselines/configs/ppo.yml
# Small MLPs; the action net starts near zero (SB3's 0.01 gain) so training starts from the
# paper's controller; log_std_init -1.5 keeps the exploration noise (std 0.22 of the
# authority) from destabilising the arbitrary-time loop. SteadyStateReward weights the
# reward before t_a by 0.05 (the benchmark scores [t_a, T]; see uam_gym.train). Rewards only
# are normalised: observations are normalised inside the environment. The action weight is
# lowered from the default 0.01 to 0.001: at 0.01 a residual of half the authority on x, y, z
# costs more reward than removing a third of a 7-cm position error gains. Rewards shape
# training only: the policy acts on the default environment's observations.
uam_gym/UAMResidual-v0:
  n_envs: 16
  n_timesteps: !!float 1.5e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  vec_env_wrapper:
    - uam_gym.train.SteadyStateReward:
        transient_weight: 0.05
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: randomized
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.001, termination: 100.0}

uam_gym/UAMGains-v0:
  n_envs: 16
  n_timesteps: !!float 1.5e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  vec_env_wrapper:
    - uam_gym.train.SteadyStateReward:
        transient_weight: 0.05
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: randomized
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.001, termination: 100.0}
