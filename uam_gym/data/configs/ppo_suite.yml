# PPO on the hardware levels (actuated, realistic, underactuated, hard; baselines/make_levels.sh
# trains with `uam-gym train --config` this file and `--scenario LEVEL`): ppo.yml with two
# changes, both measured on `realistic` (seed 0, 150k-200k steps, rollout episode length):
# - termination penalty 2000 instead of 100: there every episode ends in ~0.3 s (~28 agent
#   steps) with |theta| > 1.4, and a diverging step costs up to ~40 after SteadyStateReward's
#   0.05, so with 100 the discounted penalty saved by lasting one step longer (~0.4) is less
#   than the step's own cost and PPO learns nothing (rollout episode length flat at 26-31
#   over 200k steps, residual and gains); with 2000 the gain-schedule episodes grew from 31 to
#   40 steps within 150k.
# - gains: the schedule reaches down to rho x0.3 and Gamma x0.003 (gain_range), where the
#   level's tuned constant gains lie (rho_1 x0.47, Gamma x0.013 on realistic); the top is
#   ppo.yml's (above it the law diverges at t_a, uam_gym/_core: AgentConfig::gain_range).
# The policy is evaluated on the environment it was trained on: `uam-gym evaluate` reads
# authority, gain_range and agent_period from the training record beside the zip.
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
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: realistic
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.01, termination: 2000.0}

uam_gym/UAMGains-v0:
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
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5, activation_fn=nn.Tanh)"
  env_kwargs:
    scenario: realistic
    reward_weights: {eps1: 1.0, eps2: 0.1, action: 0.0005, termination: 2000.0}
    gain_range: [[0.3, 1.25], [0.3, 1.25], [0.003, 3.0]]
