# PPO commanding the rotors and servos (UAMDirect-v0) under the smooth cost bound: ppo-law's
# direct entry (uam_gym/data/configs/ppo_law.yml) with reward_weights {cap_shape: smooth},
# the level's other weights kept (alive 1, cost_cap 1). With the hard bound min(cost, 1) the
# step reward is flat from 0.1 s on at zero action: the arm swings under gravity to 1.4-1.8
# rad of joint error, the cost passes 1, and nothing tells the policy which way is better;
# C c / (c + C) still falls with the error there.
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
    reward_weights:
      cap_shape: smooth
