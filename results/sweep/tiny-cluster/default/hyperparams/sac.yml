AgonistAntagonist-v0:
  n_envs: 1
  n_timesteps: 200
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs:
    reward_weights:
      error: 1.0
      velocity: 0.0
      effort: 0.01
  env_wrapper:
  - mt_gym.rl.wrappers.PrecisionReward:
      band: 0.001
      band_bonus: 0.5
      abs_weight: 1.0
  - mt_gym.rl.wrappers.SignedExcitation
  learning_rate: 0.0003
  buffer_size: 1000
  batch_size: 32
  learning_starts: 100
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -4.0
  policy_kwargs:
    net_arch:
    - 16
