"""Score the benchmark's controllers under plant mismatch, sensing errors, a push and tracking,
(outputs in ``mt_gym-results/robustness/`` unless ``--out-dir`` says otherwise).

A thin CleanRL-style script over :mod:`mt_gym.benchmark.robustness` (the same code as
``mt-gym robustness``); the typed :class:`Args` below are the command-line flags. What runs::

    cases        mt_gym.benchmark.benchmark_cases(): the benchmark's 60 initial states; case k's
                 reset seeded with k
    conditions   nominal, mass x 2, F0M x 0.5 (muscle 1, both), tau x 1.5, sensor noise, one
                 period of delay, a 0.5 N s push, sine tracking: AgonistAntagonist-v0 kwargs,
                 tabled in mt_gym/benchmark/robustness/__init__.py
    controllers  tanh-PD (paper's law, mt_gym's gains) at 1 ms, switched LQR, every agent in
                 agents/{ppo,sac}/ for
                 AgonistAntagonist-v0 and AgonistAntagonistRandomized-v0 ({algo}-rand-{seed})
    evaluation   mt_gym.evaluation.rollout, 3 s at the controller's period, BenchmarkCost J
    outputs      robustness.csv, robustness.md, summary.json, robustness.png (in
                 mt_gym-results/robustness/ by default), the README block with --update-readme;
                 per-result cache in {out_dir}/cache/ (--resume)

Examples::

    python baselines/robustness.py --out-dir results/robustness --overwrite --update-readme README.md
    python baselines/robustness.py --out-dir results/robustness --resume
    python baselines/robustness.py --max-cases 5 --conditions nominal noise --out-dir /tmp/robust
"""

from __future__ import annotations

import sys

from mt_gym.benchmark.robustness import RobustnessConfig as Args
from mt_gym.cli.robustness import main

__all__ = ["Args", "main"]

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
