"""Run a seed grid or a hyperparameter search of the training pipeline on Ray (Ray Tune).

A thin CleanRL-style script over :mod:`mt_gym.sweep` (the same code as ``mt-gym sweep``): the
typed :class:`Args` below are the command-line flags (``config`` positional). What runs::

    sweep file   agents/sweeps/*.yaml (yaml.safe_load; fields in mt_gym/sweep/config.py):
                 algos x seeds x env variants, budgets, optionally a search space
    Ray          started on this machine, or a running cluster with --address auto|ray://HOST:10001
    one trial    the ordinary training run (mt_gym.rl.training.train, zoo file written per trial)
                 -> the benchmark's evaluation of the exported agent (mt_gym.benchmark.episodes.run_policy)
    search       Ray Tune with an Optuna searcher and ASHA early stopping on the validation set
    outputs      {results_dir}/: the runs and agents in the single-run layout, trials/*.json,
                 {variant}/benchmark/ (the benchmark table over the seeds), sweep.md, best/
    resume       --resume skips finished trials and continues interrupted ones from checkpoints

Examples::

    python baselines/sweep.py agents/sweeps/tiny.yaml
    python baselines/sweep.py agents/sweeps/example.yaml --max-concurrent 4
    python baselines/sweep.py agents/sweeps/example.yaml --address auto --resume
"""

from __future__ import annotations

import sys

from mt_gym.cli.sweep import SweepFlags as Args
from mt_gym.cli.sweep import main

__all__ = ["Args", "main"]

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
