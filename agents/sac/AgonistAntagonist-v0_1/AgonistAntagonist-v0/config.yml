!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - buffer_size
    - 120000
  - - ent_coef
    - auto
  - - env_kwargs
    - reward_weights:
        effort: 0.01
        error: 1.0
        velocity: 0.0
  - - env_wrapper
    - - mt_gym.rl.wrappers.PrecisionReward:
          abs_weight: 1.0
          band: 0.001
          band_bonus: 0.5
      - mt_gym.rl.wrappers.SignedExcitation
  - - gamma
    - 0.99
  - - gradient_steps
    - 1
  - - learning_rate
    - 0.0003
  - - learning_starts
    - 2000
  - - n_envs
    - 1
  - - n_timesteps
    - 120000.0
  - - normalize
    - norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - dict(net_arch=[64, 64])
  - - target_entropy
    - -4.0
  - - tau
    - 0.005
  - - train_freq
    - 1
