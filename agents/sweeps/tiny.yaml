# A tiny grid: 2 algorithms x 2 seeds at budgets of a few hundred env steps. It checks the
# machinery end to end in about a minute on 2 CPUs (tests/test_sweep.py, the site's sweep page);
# the agents it trains are not trained. Fields: mt_gym/sweep/config.py.
name: tiny
results_dir: runs/sweeps/tiny
algos: [ppo, sac]
seeds: [1, 2]
envs:
  - name: default
    id: AgonistAntagonist-v0
overrides:
  ppo: {n_envs: 2, n_steps: 64, batch_size: 64, n_epochs: 2, policy_kwargs.net_arch: [16]}
  sac: {learning_starts: 100, batch_size: 32, buffer_size: 1000, policy_kwargs.net_arch: [16]}
n_timesteps: {ppo: 256, sac: 200}
train:
  eval_freq: 0
  checkpoint_freq: 128
  n_validation: 1
  threads: 1
  tensorboard: false
evaluation:
  max_cases: 2
  analytic: true
