"""``mt-gym benchmark``: every controller on every held-out case, one cost, one table
(:mod:`mt_gym.benchmark.run`)."""

from __future__ import annotations

import json

from ..benchmark import BenchmarkConfig, run_benchmark
from ..benchmark.config import OUTPUTS
from ..ids import ENV_ID
from .scoring import parse_scoring_config, scored_policies

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym benchmark``."""
    config = parse_scoring_config(BenchmarkConfig, argv, "mt-gym benchmark", __doc__ or "")
    config.refuse_existing(OUTPUTS)  # before loading any agent
    agents = []
    if config.agents_dir:
        from ..rl.loading import load_agents

        agents = load_agents(config.agents_dir, config.algos, threads=config.threads,
                             trust_pickles=config.trust_pickles)
        if not agents:
            raise ValueError(f"agents_dir: no {'/'.join(config.algos)} agent in "
                             f"{config.agents_dir!r} ({{algo}}/{ENV_ID}_{{seed}}/); "
                             "--agents-dir '' scores the analytic controllers only")
    summary = run_benchmark(config, [*agents, *scored_policies(config.policies)])
    print(json.dumps({k: summary[k] for k in ("n_cases", "wall_time_s")}, indent=None))
    return 0
