# Residual PPO on the switched LQR (mt_gym.rl.wrappers.ResidualLQR): the policy's one action r
# is added to the LQR's signed excitation, w = clip(-K z + r, -1, 1), so r = 0 is the LQR and
# the policy learns a correction only. rl-baselines3-zoo format, as ppo.yml: `mt-gym train
# --algo ppo -conf agents/hyperparams/ppo-residual.yml` and `python -m rl_zoo3.train --algo ppo
# --env AgonistAntagonist-v0 --gym-packages mt_gym -conf agents/hyperparams/ppo-residual.yml`
# read it unchanged. 64 sub-envs on the native vector env (mt_gym.rl.env_factory), large
# batches, few epochs: the budget that trains in minutes on 2 cores.
AgonistAntagonist-v0:
  n_envs: 64
  n_timesteps: !!float 6e5
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    # error and effort as in the benchmark cost J (rho = 0.01); no velocity penalty
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
    # rest starts over the whole feasible range (0.13515 m): at 0.13 m the benchmark's
    # largest rest starts are inside it
    reset_error: 0.134
  env_wrapper:
    # half the episodes start moving, drawn as the benchmark's random cases are (other seeds)
    - mt_gym.rl.wrappers.MovingStarts: {fraction: 0.5}
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.01, abs_weight: 0.02}
    - mt_gym.rl.wrappers.ResidualLQR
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
