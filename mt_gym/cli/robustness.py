"""``mt-gym robustness``: the benchmark's controllers under plant mismatch, imperfect sensing,
a push and a moving target (:mod:`mt_gym.benchmark.robustness`)."""

from __future__ import annotations

import json

from ..benchmark.robustness import RobustnessConfig, run_robustness
from ..benchmark.robustness.config import OUTPUTS
from .scoring import parse_scoring_config, with_policies

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym robustness``."""
    config = parse_scoring_config(RobustnessConfig, argv, "mt-gym robustness", __doc__ or "")
    if not config.resume:  # before loading any agent
        config.refuse_existing(OUTPUTS)
    agents = {}
    if config.agents_dir:
        from ..rl.loading import robustness_agents

        agents = robustness_agents(config)
    summary = run_robustness(config, with_policies(agents, config.policies))
    print(json.dumps({k: summary[k] for k in ("n_cases", "n_results", "n_reused",
                                              "wall_time_s")}))
    return 0
