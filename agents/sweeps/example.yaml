# A seed grid at the zoo budgets: PPO and SAC x 3 seeds x 2 env variants = 12 training runs,
# each followed by the benchmark's evaluation on the 60 held-out cases. Run it with
#   mt-gym sweep agents/sweeps/example.yaml                  (Ray on this machine)
#   mt-gym sweep agents/sweeps/example.yaml --address auto   (on a running Ray cluster)
#   mt-gym sweep agents/sweeps/example.yaml --resume         (after an interruption)
# Every field is documented in mt_gym/sweep/config.py; agents/sweeps/search.yaml is a search.
name: example
results_dir: runs/sweeps/example
algos: [ppo, sac]
seeds: [1, 2, 3]
envs:
  - name: default                # the zoo files' env_kwargs as they are
    id: AgonistAntagonist-v0
  - name: effort-0.05            # five times the effort weight of the training reward
    id: AgonistAntagonist-v0
    kwargs:
      reward_weights: {effort: 0.05}
hyperparams:
  ppo: agents/hyperparams/ppo.yml
  sac: agents/hyperparams/sac.yml
n_timesteps: 0                   # the zoo files' n_timesteps (1.2e6 for PPO, 1.2e5 for SAC)
train:
  eval_freq: 20000
  checkpoint_freq: 50000
  n_validation: 8
  threads: 1
  tensorboard: true
evaluation:
  n_random: 39                   # the benchmark's 60 cases
  max_cases: 0
  analytic: true                 # the paper's PD and the switched LQR in the same tables
  optimal_cache: results/benchmark/optimal_cache   # J* from mt-gym benchmark's cache
