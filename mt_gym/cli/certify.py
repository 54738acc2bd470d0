"""``mt-gym certify``: the stability certificate of every controller: equilibrium, linear modes,
a common Lyapunov function and a Monte-Carlo region of attraction
(:mod:`mt_gym.benchmark.certify`)."""

from __future__ import annotations

import json

from ..benchmark.certify import CertifyConfig, run_certify
from ..benchmark.certify.config import OUTPUTS
from ..benchmark.certify.report import rewrite_report
from .scoring import parse_scoring_config, with_policies

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym certify``."""
    config = parse_scoring_config(CertifyConfig, argv, "mt-gym certify", __doc__ or "")
    if config.report_only:
        summary = rewrite_report(config.out_dir, config.update_readme)
        print(json.dumps({"controllers": len(summary["controllers"]), "rewritten": config.out_dir}))
        return 0
    config.refuse_existing(OUTPUTS)  # before loading any agent
    agents = {}
    if config.agents_dir:
        from ..rl.loading import robustness_agents

        agents = robustness_agents(config.robustness_config())
    summary = run_certify(config, with_policies(agents, config.policies))
    rows = summary["controllers"]
    proved = [r for r in rows if r["certified"]]
    print(json.dumps({"linearisation_proved": len(proved),
                      "region_holds_rest_starts": sum(
                          (r["rest_error_m"] or 0.0) > 0.0 for r in proved),
                      "controllers": len(rows), "wall_time_s": summary["wall_time_s"]}))
    return 0
