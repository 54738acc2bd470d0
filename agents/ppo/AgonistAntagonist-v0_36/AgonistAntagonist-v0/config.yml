!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 1024
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.0
  - - env_kwargs
    - reference:
        amplitude: 0.02
        kind: random
      reset_error: 0.115
      reward_weights:
        effort: 0.01
        error: 1.0
        velocity: 0.0
  - - env_wrapper
    - - mt_gym.rl.wrappers.MovingStarts:
          error: 0.115
          fraction: 0.5
      - mt_gym.rl.wrappers.PrecisionReward:
          abs_weight: 0.02
          band: 0.001
          band_bonus: 0.01
      - mt_gym.rl.wrappers.ResidualTrackingLQR:
          outer_error:
          - 0.09
          - 0.115
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.99
  - - learning_rate
    - lin_3e-4
  - - max_grad_norm
    - 0.5
  - - n_envs
    - 64
  - - n_epochs
    - 5
  - - n_steps
    - 64
  - - n_timesteps
    - 1200000.0
  - - normalize
    - norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2.5, ortho_init=True)
