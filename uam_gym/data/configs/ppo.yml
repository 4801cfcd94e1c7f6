# PPO hyperparameters in rl-zoo3's format (one entry per environment id). Used by
#   uam-gym train --env residual --algo ppo ...
#   python -m rl_zoo3.train --algo ppo --env uam_gym/UAMResidual-v0 --gym-packages uam_gym \
#       --conf-file uam_gym/data/configs/ppo.yml     (uam_gym.baselines.config("ppo"))
# The shipped policies (uam_gym/data/policies/) were trained with exactly this file (then at
# baselines/configs/ppo.yml; only these comments changed since).
#
# - The action net starts near zero (SB3's 0.01 gain), so training starts from the paper's
#   controller; log_std_init -1.5 keeps the exploration noise (std 0.22 of the authority) from
#   destabilising the arbitrary-time loop.
# - SteadyStateReward weights the reward before t_a by 0.05: the benchmark scores [t_a, T],
#   and without it the ~300 transient steps carry most of an episode's return (uam_gym.training.train).
# - gamma 0.995 (a 2-s horizon at the 10-ms agent period): measured on validation seeds
#   1000-1019, 64x64 with gamma 0.99 reached -22 % position / -48 % joint RMSE at 2M steps,
#   128x128 with gamma 0.995 -25 % / -42 % at 3M; lowering the residual's action weight to
#   0.001 did not help (-18 % / -42 % at 3M), so the residual keeps the default reward.
# - Gains: the action weight is lowered to 0.0005, since the default 0.01 |a|^2 (up to 0.03
#   per step for a = ±1) outweighs the squared tracking error (~0.005 per step) and pins the
#   schedule to the nominal gains.
# - Rewards only are normalised; observations are normalised inside the environment, so the
#   saved zip acts on raw observations.
uam_gym/UAMResidual-v0:
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  vec_env_wrapper:
    - uam_gym.training.train.SteadyStateReward:
        transient_weight: 0.05
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: randomized

uam_gym/UAMGains-v0:
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  vec_env_wrapper:
    - uam_gym.training.train.SteadyStateReward:
        transient_weight: 0.05
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: randomized
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.0005, termination: 100.0}
