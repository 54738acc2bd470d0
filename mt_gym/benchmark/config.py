"""The benchmark's settings: one typed object, read by the runner and the report alike."""

from __future__ import annotations

from dataclasses import dataclass

from ..checks import require_non_negative_int
from ..outputs import RESULTS_ROOT, ReportOptions, readme_option
from .cases import BENCHMARK_SEED
from .exported import COMMITTED_POLICIES
from .learned import SHIPPED_AGENTS

__all__ = ["BenchmarkConfig", "OUTPUTS", "check_algos"]

#: The algorithms of the agents the benchmarks load (those ``mt-gym train`` trains).
AGENT_ALGOS = ("ppo", "sac")


def check_algos(algos: tuple[str, ...]) -> None:
    """Refuse an algorithm the benchmarks cannot load (``--algos a2c``)."""
    unknown = [a for a in algos if a not in AGENT_ALGOS]
    if unknown:
        raise ValueError(f"algos: {unknown} not among the agents' algorithms {list(AGENT_ALGOS)}")


#: The outputs whose presence in out_dir needs ``overwrite`` (the report and its tables).
OUTPUTS = ("benchmark.csv", "benchmark.md", "summary.json")


@dataclass
class ScoringOptions(ReportOptions):
    """What the commands that score agents share (benchmark, robustness): which agents and
    exported policies, on which cases, with how many threads."""

    agents_dir: str = SHIPPED_AGENTS
    """folder with {algo}/{env}_{seed}/ agents: 'shipped' for those installed with mt_gym,
    '' for none; it must hold at least one"""
    algos: tuple[str, ...] = AGENT_ALGOS
    """agent algorithms"""
    policies: tuple[str, ...] = COMMITTED_POLICIES
    """exported policies ({family}_{seed}.npz files or glob patterns, mt_gym.benchmark.exported)
    scored beside the agents; none matching adds none (the default names results/jax's, from
    the repository's root); --policies alone: none; with --agents-dir '' none unless given"""
    n_random: int = 39
    """random cases (besides the 21 fixed)"""
    seed: int = BENCHMARK_SEED
    """seed of the random cases"""
    max_cases: int = 0
    """use only the first N cases (0: all)"""
    progress: bool = True
    """show progress"""
    threads: int = 1
    """torch CPU threads (for the agents)"""
    trust_pickles: bool = False
    """allow agents whose files need unpickling (only vecnormalize.pkl, no .npz, or a model
    entry that only a pickle holds): pickles can run code, so only for folders you trust"""

    def __post_init__(self) -> None:
        for name in ("n_random", "max_cases"):
            require_non_negative_int(name, getattr(self, name))
        check_algos(self.algos)


@dataclass
class BenchmarkConfig(ScoringOptions):
    """Settings of :func:`mt_gym.benchmark.run_benchmark` (the flags of ``mt-gym benchmark``)."""

    out_dir: str = f"{RESULTS_ROOT}/benchmark"
    """output folder (results/benchmark holds the committed outputs)"""
    optimal_cache: str = f"{RESULTS_ROOT}/optimal_cache"
    """cache of the optimal-control solutions (results/benchmark/optimal_cache: the committed)"""
    optimal: bool = True
    """include J*, the optimal-control reference (the best local optimum IPOPT finds)"""
    update_readme: str = readme_option()
    """README whose benchmark block is rewritten, and then also {agents_dir}/README.md's
    agents table ('' to leave both alone)"""
    save_trajectories: str = "paper"
    """trajectories to save: paper, all or none"""

    def __post_init__(self) -> None:
        if self.save_trajectories not in ("paper", "all", "none"):
            raise ValueError("save_trajectories must be 'paper', 'all' or 'none', got "
                             f"{self.save_trajectories!r}")
        super().__post_init__()
