"""Score every controller on the held-out benchmark cases and write ``results/benchmark/``.

A thin CleanRL-style script over :mod:`mt_gym.benchmark` (the same code as
``mt-gym benchmark``); the typed :class:`Args` below are the command-line flags. What runs::

    cases        mt_gym.benchmark.benchmark_cases(): 60 seeded initial states (paper's 5 cm case,
                 rest errors from 0.8 to 130 mm, random moving/active starts)
    controllers  paper's PD at 1 ms and at 10 ms, switched LQR, every agent in agents/{ppo,sac}/,
                 the optimal-control bound (CasADi, cached in results/benchmark/optimal_cache)
    evaluation   mt_gym.evaluation.rollout on the plain env, 3 s, BenchmarkCost J + metrics
    outputs      benchmark.csv, benchmark.md, summary.json, trajectories.npz, three plots,
                 the README block and the table of agents/README.md, all written atomically

Examples::

    python baselines/benchmark.py
    python baselines/benchmark.py --max-cases 5 --readme '' --out-dir /tmp/bench
"""

from __future__ import annotations

import sys

from mt_gym.benchmark import BenchmarkConfig as Args
from mt_gym.cli.benchmark import main

__all__ = ["Args", "main"]

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
