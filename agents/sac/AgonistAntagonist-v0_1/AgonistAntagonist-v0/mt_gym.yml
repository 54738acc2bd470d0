algo: sac
env_id: AgonistAntagonist-v0
seed: 1
n_timesteps: 120000
hyperparams_file: agents/hyperparams/sac.yml
hyperparams:
  n_envs: 1
  n_timesteps: 120000.0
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
  buffer_size: 120000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -4.0
  policy_kwargs:
    net_arch:
    - 64
    - 64
args:
  algo: sac
  seed: 1
  n_timesteps: 0
  env_id: AgonistAntagonist-v0
  hyperparams: agents/hyperparams/sac.yml
  runs_dir: runs
  save_dir: agents
  eval_freq: 5000
  n_validation: 8
  checkpoint_freq: 50000
  resume: ''
  progress: false
  tensorboard: true
  threads: 1
  verbose: 0
command: mt-gym train --algo sac --seed 1 --hyperparams agents/hyperparams/sac.yml
  --runs-dir runs --save-dir agents --no-progress --eval-freq 5000
run_dir: runs/AgonistAntagonist-v0__sac__1__1797212871
versions:
  python: 3.11.7
  mt_gym: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  platform: Linux-6.18.44-fc-v1607-x86_64-with-glibc2.36
action_wrapper: gymnasium.wrappers.RescaleAction to [-1, 1]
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
trained_timesteps: 120000
wall_time_s: 1785.1
exported: best on validation
best:
  timesteps: 95000
  success_rate: 1.0
  mean_J: 0.00930297952527352
steps_per_s: 67.2
