name: tiny
results_dir: runs/sweeps/tiny
algos:
- ppo
- sac
seeds:
- 1
- 2
envs:
- name: default
  id: AgonistAntagonist-v0
overrides:
  ppo:
    n_envs: 2
    n_steps: 64
    batch_size: 64
    n_epochs: 2
    policy_kwargs.net_arch:
    - 16
  sac:
    learning_starts: 100
    batch_size: 32
    buffer_size: 1000
    policy_kwargs.net_arch:
    - 16
n_timesteps:
  ppo: 256
  sac: 200
train:
  eval_freq: 0
  checkpoint_freq: 128
  n_validation: 1
  threads: 1
  tensorboard: false
evaluation:
  max_cases: 2
  analytic: true
