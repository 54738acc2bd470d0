algo: ppo
env_id: AgonistAntagonist-v0
seed: 40
n_timesteps: 1200000
hyperparams_file: agents/hyperparams/ppo-residual-track.yml
hyperparams:
  n_envs: 64
  n_timesteps: 1200000.0
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs:
    reward_weights:
      error: 1.0
      velocity: 0.0
      effort: 0.01
    reference:
      kind: random
      amplitude: 0.02
    reset_error: 0.115
  env_wrapper:
  - mt_gym.rl.wrappers.MovingStarts:
      fraction: 0.5
      error: 0.115
  - mt_gym.rl.wrappers.PrecisionReward:
      band: 0.001
      band_bonus: 0.01
      abs_weight: 0.02
  - mt_gym.rl.wrappers.ResidualTrackingLQR:
      outer_error:
      - 0.09
      - 0.115
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2.5,
    ortho_init=True)
args:
  out_dir: agents
  overwrite: false
  algo: ppo
  seed: 40
  n_timesteps: 0
  env_id: AgonistAntagonist-v0
  hyperparams: agents/hyperparams/ppo-residual-track.yml
  runs_dir: '{outside}/runs'
  eval_freq: 100000
  export: best
  n_validation: 8
  validate_on: nominal
  checkpoint_freq: 50000
  resume: ''
  progress: false
  tensorboard: true
  threads: 1
  verbose: 0
command: mt-gym train --algo ppo --hyperparams agents/hyperparams/ppo-residual-track.yml
  --seed 40 --out-dir agents --runs-dir {outside}/runs --eval-freq 100000 --no-progress
run_dir: '{outside}/AgonistAntagonist-v0__ppo__40__1797886710778003645'
versions:
  python: 3.11.7
  mt_gym: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  platform: Linux-6.18.44-fc-v4990-x86_64-with-glibc2.36
validation_states:
- - 0.03
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
- - -0.03
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
- - 0.08
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
- - -0.08
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
- - 0.020014105089800435
  - 0.18542314697560391
  - 10.90612947624516
  - 7.270350631018516
  - 0.12221878598939424
  - 0.07656331809016564
- - 0.047209685225753445
  - -0.027672479576345665
  - 9.50506467357464
  - 9.498038874411048
  - 0.11369499640293222
  - 0.10791842068632684
- - 0.040305794241406595
  - -0.15789587046763393
  - 12.59564288187346
  - 16.20010861578318
  - 0.1514813531949405
  - 0.13598772056929417
- - -0.05603386101927126
  - -0.00408136358001801
  - 7.96076597052788
  - 0.5784776008608145
  - 0.08433587390924656
  - 0.006769098687853293
- - -0.05999625502110095
  - -0.13197201429732375
  - 19.42557949067485
  - 2.848531715304676
  - 0.1653123643661555
  - 0.025598205888982054
- - -0.07358965664249098
  - -0.13429530355657437
  - 14.609197313385476
  - 1.2898352008795404
  - 0.15558037648840758
  - 0.014877037572589492
- - -0.030113620539234567
  - -0.1554925968064306
  - 2.76275455850691
  - 0.9705330574495721
  - 0.0315512716940775
  - 0.008655900684384155
- - 0.03827999313886493
  - 0.0778776134630379
  - 5.281473883067691
  - 10.728866190589423
  - 0.04563324899170425
  - 0.09254750675406709
resumed_from_timesteps: null
trained_timesteps: 1200128
wall_time_s: 109.2
exported: best on validation
best:
  timesteps: 100032
  success_rate: 0.9166666666666666
  mean_J: 0.00916951893439817
  sha256:
    best_model: 773f9b41319b9edb40b2eb800138f7863d480fced4a977557ae161e44a4f99af
    best_vecnormalize: daa2f965efbc80ad100db65dfc292d7b44529daf526790a6ccd36ff6b560768f
exported_validation:
  timesteps: 100032
  success_rate: 0.9166666666666666
  mean_J: 0.00916951893439817
steps_per_s: 10993.1
