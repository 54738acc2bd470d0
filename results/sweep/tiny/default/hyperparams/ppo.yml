AgonistAntagonist-v0:
  n_envs: 2
  n_timesteps: 256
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
      band_bonus: 0.05
      abs_weight: 0.1
  - mt_gym.rl.wrappers.SignedExcitation
  n_steps: 64
  batch_size: 64
  n_epochs: 2
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
    - 16
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true
