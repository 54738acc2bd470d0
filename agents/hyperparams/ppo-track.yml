# Residual PPO on the tracking LQR (mt_gym.rl.wrappers.ResidualTrackingLQR), trained where the
# analytic controllers lose: a plant drawn per episode (the randomised env's ranges), sensor
# noise, an observation delay of 0 or 1 control period drawn per episode, and a moving target
# whose (r, ṙ) the policy observes. rl-baselines3-zoo format, as ppo.yml.
AgonistAntagonist-v0:
  n_envs: 64
  n_timesteps: !!float 1.2e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
    reset_error: 0.09
    randomization: true
    observation_noise: 0.003
    observation_delay: [0, 1]
    reference: {kind: random, amplitude: 0.02, rest_fraction: 0.5}
  env_wrapper:
    - mt_gym.rl.wrappers.MovingStarts: {fraction: 0.5, error: 0.09}
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.01, abs_weight: 0.02}
    - mt_gym.rl.wrappers.ResidualTrackingLQR
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2.5, ortho_init=True)"
