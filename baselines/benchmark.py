"""Score every controller on the held-out benchmark cases (outputs in
``mt_gym-results/benchmark/`` unless ``--out-dir`` says otherwise).

A thin CleanRL-style script over :mod:`mt_gym.benchmark` (the same code as
``mt-gym benchmark``); the typed :class:`Args` below are the command-line flags. What runs::

    cases        mt_gym.benchmark.benchmark_cases(): 60 seeded initial states (paper's 5 cm case,
                 rest errors from 0.8 to 130 mm, random moving/active starts)
    controllers  tanh-PD (paper's law, mt_gym's gains) at 1 and 10 ms, switched LQR, every agent in
                 agents/{ppo,sac}/,
                 J*, the best local optimum IPOPT finds (CasADi, cached in results/benchmark/optimal_cache)
    evaluation   mt_gym.evaluation.rollout on the plain env, 3 s, BenchmarkCost J + metrics
    outputs      benchmark.csv, benchmark.md, summary.json, trajectories.npz, three plots,
                 all written atomically; with --update-readme README.md also the README block
                 and the table of agents/README.md

Examples::

    python baselines/benchmark.py --max-cases 5 --out-dir /tmp/bench
    # regenerate the committed outputs and the README's table:
    python baselines/benchmark.py --out-dir results/benchmark --overwrite \
        --optimal-cache results/benchmark/optimal_cache --update-readme README.md
"""

from __future__ import annotations

import sys

from mt_gym.benchmark import BenchmarkConfig as Args
from mt_gym.cli.benchmark import main

__all__ = ["Args", "main"]

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
