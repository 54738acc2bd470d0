"""``mt-gym bench-env``: how fast the env steps and trains, against Gymnasium's own envs
(:mod:`mt_gym.speed`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..checks import require_positive_int
from ..outputs import RESULTS_ROOT, ReportOptions
from .args import parse_dataclass

__all__ = ["BenchEnvFlags", "main"]


@dataclass
class BenchEnvFlags(ReportOptions):
    """The flags of ``mt-gym bench-env`` (the full settings are :class:`mt_gym.speed.SpeedArgs`)."""

    out_dir: str = f"{RESULTS_ROOT}/speed"
    """output folder for speed.json and speed.md"""
    repeats: int = 5
    """interleaved repeats per measurement; the report takes medians"""
    quick: bool = False
    """tiny budgets (a smoke run, numbers meaningless)"""

    def __post_init__(self) -> None:
        require_positive_int("repeats", self.repeats)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym bench-env``."""
    from ..speed import SpeedArgs, render_markdown, run

    flags = parse_dataclass(BenchEnvFlags, argv, prog="mt-gym bench-env",
                            description=__doc__ or "")
    args = SpeedArgs(out_dir=flags.out_dir, overwrite=flags.overwrite,
                     update_readme=flags.update_readme, repeats=flags.repeats)
    if flags.quick:
        args.repeats = min(args.repeats, 2)
        args.single_steps, args.vector_sizes, args.vector_env_steps = 500, (1, 64), 2_000
        args.sync_max_envs, args.train_sizes, args.train_steps = 64, (4,), 256
        args.large_envs, args.variant_envs = 2048, 64
    results = run(args)
    print(render_markdown(results))
    print(f"wrote {Path(args.out_dir) / 'speed.json'} and {Path(args.out_dir) / 'speed.md'}")
    return 0
