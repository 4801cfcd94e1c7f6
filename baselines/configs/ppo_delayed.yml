# PPO for the residual on the paper's law (K-FRI) on the ladder's `delayed` rung (the paper's
# controller lasts 70 of the 100 test episodes there): uam_gym/data/configs/ppo_law.yml's
# residual with the hardware levels' survival reward (_core.HARDWARE_REWARD_WEIGHTS; the
# ideal-plant levels' default has no alive bonus and an uncapped step cost, under which a
# crash ends the cost sooner) and K-FRI, the paper's estimator. Used by
# baselines/make_learned.sh.
uam_gym/UAMResidual-v0:
  n_envs: 16
  n_timesteps: 1000000.0
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  vec_env_wrapper:
  - uam_gym.training.train.SteadyStateReward:
      transient_weight: 0.05
  normalize: dict(norm_obs=False, norm_reward=True)
  policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-2.0,
    activation_fn=nn.Tanh)
  env_kwargs:
    scenario: delayed
    estimator: kfri
    authority:
    - 4.0
    - 4.0
    - 4.0
    - 0.5
    - 0.5
    - 0.5
    - 0.5
    - 0.5
    reward_weights:
      eps1: 1.0
      eps2: 0.1
      action: 0.01
      action_rate: 0.01
      termination: 100.0
      alive: 1.0
      cost_cap: 1.0
