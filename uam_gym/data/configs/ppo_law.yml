# PPO for a residual on a level's best analytic law (`uam-gym train --env residual --config
# ppo-law --scenario LEVEL --base uam_gym/data/levels/LEVEL/tuned-pd/s0.json`, or --base
# geometric) and for the direct env, on the hardware levels. ppo_suite.yml with these changes:
# - the level's own reward (no reward_weights): the survival reward of the hardware levels
#   (alive bonus, capped step cost, action-rate term; _core.DEFAULT_REWARD_WEIGHTS), under
#   which lasting longer never scores worse;
# - the residual's authority 4 N on the position rows and 0.5 N m on the others: the lumped
#   disturbance on `realistic` is about 1 N rms (3.1 N at most) on the position rows and
#   0.15-0.17 N m rms (0.41 at most) on the others (seed 1000, info["d"]), so this can cancel
#   it; the level's authority (17 N, 2.4 N m: sized to turn the paper's law into a PD) makes
#   exploration crash a law that flies: Gaussian actions of std 0.1 at that authority
#   terminated 17 of 17 episodes of the default PD on `realistic`, std 0.22 at 4 N / 0.5 N m
#   none of the tuned PD's (16 envs x 3000 steps);
# - log_std_init -2 (std 0.135) for the residual: exploration that does not crash the law.
uam_gym/UAMResidual-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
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
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-2.0, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: realistic
    estimator: none
    authority: [4.0, 4.0, 4.0, 0.5, 0.5, 0.5, 0.5, 0.5]

uam_gym/UAMDirect-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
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
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: realistic
    estimator: none
