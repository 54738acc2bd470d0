"""``mt-gym robustness``: the benchmark's controllers under plant mismatch, imperfect sensing,
a push and a moving target (:mod:`mt_gym.benchmark.robustness`)."""

from __future__ import annotations

import dataclasses
import json

from ..benchmark.agents import require_agents_dir
from ..benchmark.robustness import RobustnessConfig, run_robustness
from ..rl.zoo import resolve_agents_dir
from .args import parse_dataclass

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym robustness`` and ``baselines/robustness.py``."""
    config = parse_dataclass(RobustnessConfig, argv, prog="mt-gym robustness",
                             description=__doc__ or "")
    config = dataclasses.replace(config, agents_dir=resolve_agents_dir(config.agents_dir))
    require_agents_dir(config.agents_dir)
    agents = {}
    if config.agents_dir:
        from ..rl.agent import robustness_agents

        agents = robustness_agents(config)
    summary = run_robustness(config, agents)
    print(json.dumps({k: summary[k] for k in ("n_cases", "n_results", "n_reused",
                                              "wall_time_s")}))
    return 0
