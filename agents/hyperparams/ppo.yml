# rl-baselines3-zoo format: `python -m rl_zoo3.train --algo ALGO --env ENV_ID --gym-packages mt_gym
# -conf agents/hyperparams/ALGO.yml` trains on it unchanged, and so does `mt-gym train`, which reads
# it with yaml.safe_load and parses policy_kwargs without eval (mt_gym.rl.hyperparams). The
# env_wrapper list is the whole wrapper stack (SignedExcitation maps the policy's w in [-1, 1]
# onto the excitations).
AgonistAntagonist-v0: &ppo_nominal
  n_envs: 8
  n_timesteps: !!float 1.2e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    # error and effort as in the benchmark cost J (rho = 0.01); no velocity penalty
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
    # rest starts up to 130 mm (the env's default 100 mm left PPO failing beyond it)
    reset_error: 0.13
  env_wrapper:
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.05, abs_weight: 0.1}
    - mt_gym.rl.wrappers.SignedExcitation
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0, ortho_init=True)"

# The same settings on the randomised plant (mt_gym.variants.ParameterRandomization defaults);
# validation, and so the exported checkpoint, stays on the nominal plant.
AgonistAntagonistRandomized-v0:
  <<: *ppo_nominal
