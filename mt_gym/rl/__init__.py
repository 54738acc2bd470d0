"""Reinforcement-learning baselines (extra ``rl``): training, shipped agents, the benchmark.

``import mt_gym`` never imports this package, and only the modules that need them import
torch and stable-baselines3 (``agent``, ``training``, ``callbacks``, ``envs`` for the SB3
vector env), so the case set, the metrics and the hyperparameter loader stay light.

Modules
-------
hyperparams  rl-baselines3-zoo ``hyperparams/{algo}.yml`` files, read with ``yaml.safe_load``
wrappers     the training-only wrappers (action rescaling to [-1, 1], precision shaping)
envs         the env factory of the training pipeline (wrapper stack, vector env, VecNormalize)
cases        the validation set (training) and the held-out benchmark case set
metrics      per-episode metrics in physical units
agent        :func:`load_agent`: a shipped agent as an object with ``predict()``
callbacks    validation on the fixed validation set, checkpoints for ``--resume``
training     ``mt-gym train`` (``baselines/train.py``)
benchmark    ``mt-gym benchmark`` (``baselines/benchmark.py``)
report       the benchmark's csv, markdown, plots and README block
robustness   ``mt-gym robustness`` (``baselines/robustness.py``): the benchmark's controllers
             under plant mismatch, sensor noise and delay, a push and a moving target
robustness_report  its summaries, tables, heatmap and README blocks
vec_wrappers vector versions of the training wrappers, for the native vector env
"""

ENV_ID = "AgonistAntagonist-v0"

__all__ = ["ENV_ID"]
