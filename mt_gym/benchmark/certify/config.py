"""The settings of ``mt-gym certify``."""

from __future__ import annotations

from dataclasses import dataclass

from ...checks import require_non_negative_int
from ...outputs import RESULTS_ROOT, ReportOptions
from ..exported import COMMITTED_POLICIES
from ..learned import SHIPPED_AGENTS
from ..robustness import RobustnessConfig

__all__ = ["OUTPUTS", "CertifyConfig"]

#: The files ``mt-gym certify`` writes in its ``--out-dir``.
OUTPUTS = ("certify.md", "certify.png", "summary.json")


@dataclass
class CertifyConfig(ReportOptions):
    """Settings of :func:`run_certify` (the flags of ``mt-gym certify``)."""

    out_dir: str = f"{RESULTS_ROOT}/certify"
    """output folder"""
    agents_dir: str = SHIPPED_AGENTS
    """folder with {algo}/{env}_{seed}/ agents: 'shipped' for those installed with mt_gym,
    '' for none"""
    controllers: tuple[str, ...] = ()
    """only these controllers or families, e.g. pd-1ms lqr ppo-rand (none: all)"""
    policies: tuple[str, ...] = COMMITTED_POLICIES
    """exported policies ({family}_{seed}.npz files or glob patterns, mt_gym.benchmark.exported)
    scored beside the agents; none matching adds none (the default names results/jax's, from
    the repository's root); --policies alone: none; with --agents-dir '' none unless given"""
    benchmark_dir: str = "results/benchmark"
    """benchmark outputs whose summary.json gives success and J"""
    robustness_dir: str = "results/robustness"
    """robustness outputs, for the nominal success and J of controllers the benchmark lacks"""
    n_directions: int = 2000
    """states sampled on and inside each level set (at least 10)"""
    seed: int = 0
    """seed of the sampling"""
    threads: int = 1
    """torch CPU threads (for the agents)"""
    progress: bool = True
    """show progress"""
    report_only: bool = False
    """rewrite certify.md, certify.png and the README block from out_dir's summary.json,
    certifying nothing"""

    def __post_init__(self) -> None:
        require_non_negative_int("seed", self.seed)
        if require_non_negative_int("n_directions", self.n_directions) < 10:
            raise ValueError(f"n_directions must be an integer >= 10, got {self.n_directions!r}")

    def robustness_config(self) -> RobustnessConfig:
        """The robustness settings that select the same controllers (and load their agents)."""
        return RobustnessConfig(agents_dir=self.agents_dir, controllers=self.controllers,
                                policies=self.policies, threads=self.threads, progress=False)

    def occupied_outputs(self) -> list[str]:
        """The outputs already in ``out_dir``."""
        return self.existing(OUTPUTS)
