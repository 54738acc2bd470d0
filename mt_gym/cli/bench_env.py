"""``mt-gym bench-env``: how fast the env steps and trains, against Gymnasium's own envs
(:mod:`mt_gym.speed`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..checks import require_positive_int
from ..files import RESULTS_ROOT
from .args import parse_dataclass

__all__ = ["main"]


@dataclass
class BenchEnvFlags:
    """The flags of ``mt-gym bench-env`` (the full settings are :class:`mt_gym.speed.SpeedArgs`)."""

    out: str = f"{RESULTS_ROOT}/speed"
    """output folder for speed.json and speed.md"""
    repeats: int = 5
    """interleaved repeats per measurement; the report takes medians"""
    quick: bool = False
    """tiny budgets (a smoke run, numbers meaningless)"""
    update_readme: str = ""
    """README whose speed block is rewritten with the results ('' to skip)"""

    def __post_init__(self) -> None:
        require_positive_int("repeats", self.repeats)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym bench-env`` and ``baselines/bench_env.py``."""
    from ..speed import SpeedArgs, render_markdown, run

    flags = parse_dataclass(BenchEnvFlags, argv, prog="mt-gym bench-env",
                            description=__doc__ or "")
    args = SpeedArgs(out=Path(flags.out), repeats=flags.repeats,
                     update_readme=Path(flags.update_readme) if flags.update_readme else None)
    if flags.quick:
        args.repeats = min(args.repeats, 2)
        args.single_steps, args.vector_sizes, args.vector_env_steps = 500, (1, 64), 2_000
        args.sync_max_envs, args.train_sizes, args.train_steps = 64, (4,), 256
        args.large_envs, args.variant_envs = 2048, 64
    results = run(args)
    print(render_markdown(results))
    print(f"wrote {args.out / 'speed.json'} and {args.out / 'speed.md'}")
    return 0
