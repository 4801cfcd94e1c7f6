# RLlib PPO (new API stack) on the residual env, the counterpart of ppo.yml's SB3 entry.
# Each key below is a PPOConfig method and its keyword arguments:
#   uam_gym.rllib.ppo_config()  ->  PPOConfig().environment(...).env_runners(...)...
# Sizes follow ppo.yml (16 envs x 256 steps per iteration, minibatches of 1024, 5 epochs,
# gamma 0.995, 128x128 tanh nets, log_std_init -1.5, the SteadyStateReward weight 0.05
# before t_a); RLlib normalises no reward, so its learning curve is not SB3's. Each env
# runner steps its 8 envs in one Rust batch (vector_entry_point).
env: uam_gym/UAMResidual-v0
# A free log-std started at -1.5 (std 0.22 of the authority; uam_gym.rllib.initial_log_std).
# RLlib's default std of 1 ends randomised episodes by divergence: measured on the first
# iteration of this config, 17 episodes ended within the 4096 steps (134 steps on average)
# with the default, 1 with -1.5.
log_std_init: -1.5
environment:
  env_config:
    scenario: randomized
    transient_weight: 0.05
env_runners:
  num_env_runners: 2
  num_envs_per_env_runner: 8
  gym_env_vectorize_mode: vector_entry_point
  rollout_fragment_length: 256
  num_cpus_per_env_runner: 1
learners:
  num_learners: 0
training:
  train_batch_size_per_learner: 4096
  minibatch_size: 1024
  num_epochs: 5
  gamma: 0.995
  lambda_: 0.95
  lr: 3.0e-4
  clip_param: 0.2
  vf_clip_param: 100.0
  entropy_coeff: 0.0
  grad_clip: 0.5
rl_module:
  model_config:
    fcnet_hiddens: [128, 128]
    fcnet_activation: tanh
    vf_share_layers: false
    free_log_std: true
debugging:
  seed: 0
