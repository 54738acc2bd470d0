# Residual PPO on the tracking LQR (mt_gym.rl.wrappers.ResidualTrackingLQR) for a moving
# target whose (r, dr/dt) the policy observes: the policy's one action r is added to the
# tracking LQR's signed excitation (switched LQR plus the reference's ramp feed-forward), whole
# within 9 cm of the target and faded out beyond (none past 11.5 cm, the largest start it
# trains from; further out the LQR brings the mass in alone). Trained on AgonistAntagonist-v0
# with a random reference (3 sines between 0.1 and 0.5 Hz, |r| <= 2 cm); an agent of it acting
# on the 6-entry regulation task sees r = dr/dt = 0
# (mt_gym.rl.loading.TrainedAgent.fit_observation). rl-baselines3-zoo format, as ppo.yml:
# `mt-gym train --algo ppo -conf agents/hyperparams/ppo-residual-track.yml`. 64 sub-envs on the native
# vector env, large batches, few epochs: about 2 min per seed on 2 cores.
AgonistAntagonist-v0:
  n_envs: 64
  n_timesteps: !!float 1.2e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    # error and effort as in the benchmark cost J (rho = 0.01); no velocity penalty
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
    reference: {kind: random, amplitude: 0.02}
    # rest starts within 11.5 cm of the moving target, the most the feasible range allows
    # with |r| <= 2 cm
    reset_error: 0.115
  env_wrapper:
    # half the episodes start moving, drawn as the benchmark's random cases are (other seeds)
    - mt_gym.rl.wrappers.MovingStarts: {fraction: 0.5, error: 0.115}
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.01, abs_weight: 0.02}
    # the fade [m]: whole residual within E_0, none beyond E_1 (the largest training start)
    - mt_gym.rl.wrappers.ResidualTrackingLQR: {outer_error: [0.09, 0.115]}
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

# The same residual built to hold under delay, sensor noise and plant mismatch
# (`ppo-residual-track-history-rand` in the robustness tables): trained on the randomised plant
# (ParameterRandomization() per episode, F0M log-uniform) with a 0-1 period observation delay
# per episode, the last excitations observed (LastExcitation: what moved the delayed state
# since), starts out to 13 cm at rest and moving, and the residual closed near the moving
# target as well (near_gate: within about 2 cm and 0.2 m/s the tracking LQR acts alone, since
# with both excitations and forces at zero the mass stays where it is and pilots learnt to
# cancel the LQR off target). Starts of 13 cm leave room for only a 2 mm reference
# (amplitude) in the randomised plant's feasible range; the policy follows larger ones through
# the LQR's feed-forward. Three times the nominal budget, and 4x the gradient steps per sample
# (batch 512, 10 epochs); the final policy is exported (`--export final`, validated every 400 k
# steps for the curve only). Wall times in agents/README.md.
AgonistAntagonistRandomized-v0:
  n_envs: 64
  n_timesteps: !!float 3.6e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
    reference: {kind: random, amplitude: 0.002}
    reset_error: 0.13
    observation_delay: [0, 1]
    # the default randomisation with F0M log-uniform: as likely halved as doubled, so more weak
    # muscles (below x 0.6 in 37 % of the draws instead of 25 %)
    randomization: {max_isometric_force: {loguniform: [0.4, 1.2]}}
  env_wrapper:
    - mt_gym.rl.wrappers.MovingStarts: {fraction: 0.5, error: 0.13}
    - mt_gym.rl.wrappers.LastExcitation
    - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.01, abs_weight: 0.02}
    - mt_gym.rl.wrappers.ResidualTrackingLQR: {outer_error: [0.2, 0.25], near_gate: [0.02, 0.2]}
  n_steps: 64
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2.5, ortho_init=True)"
