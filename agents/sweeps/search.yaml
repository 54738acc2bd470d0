# A hyperparameter search of PPO: 16 Optuna samples, each trained 300k steps with a report
# every 50k steps on the validation set, and ASHA stopping the worse half at each rung. The
# best configuration is written as a zoo file to {results_dir}/best/default/ppo.yml.
#   mt-gym sweep agents/sweeps/search.yaml --max-concurrent 4
# Every field is documented in mt_gym/sweep/config.py.
name: search
results_dir: runs/sweeps/search
algos: [ppo]
seeds: [1]                       # a search trains each sample with the first seed
n_timesteps: 300000
train:
  eval_freq: 50000
  checkpoint_freq: 50000
  n_validation: 8
  tensorboard: false
evaluation:
  max_cases: 0
search:
  num_samples: 16
  metric: validation_J           # mean benchmark cost J on the validation set (min)
  searcher: optuna
  scheduler: asha
  report_every: 50000
  grace_period: 2
  reduction_factor: 2
  seed: 0
  space:
    ppo:
      learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
      n_steps: {choice: [256, 512, 1024]}
      gae_lambda: {uniform: [0.9, 0.99]}
      ent_coef: {loguniform: [1.0e-6, 1.0e-2]}
      policy_kwargs.net_arch: {choice: [[64, 64], [128, 128]]}
      policy_kwargs.log_std_init: {uniform: [-2.0, 0.0]}
