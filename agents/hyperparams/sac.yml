# rl-baselines3-zoo format: `python -m rl_zoo3.train --algo ALGO --env ENV_ID --gym-packages mt_gym
# -conf agents/hyperparams/ALGO.yml` trains on it unchanged, and so does `mt-gym train`, which reads
# it with yaml.safe_load and parses policy_kwargs without eval (mt_gym.rl.hyperparams). The
# env_wrapper list is the whole wrapper stack (SignedExcitation maps the policy's w in [-1, 1]
# onto the excitations).
AgonistAntagonist-v0: &sac_nominal
  n_envs: 1
  n_timesteps: !!float 1.2e5
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
  env_wrapper:
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.5, abs_weight: 1.0}
    - mt_gym.rl.wrappers.SignedExcitation
  learning_rate: !!float 3e-4
  buffer_size: 120000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -4.0
  policy_kwargs: "dict(net_arch=[64, 64])"

# The same settings on the randomised plant (mt_gym.variants.ParameterRandomization defaults);
# validation, and so the exported checkpoint, stays on the nominal plant.
AgonistAntagonistRandomized-v0:
  <<: *sac_nominal
