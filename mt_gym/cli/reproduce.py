"""``mt-gym reproduce``: the paper's analysis, Figs. 4-7 and the report, from one command
(:func:`mt_gym.analysis.reproduce.reproduce`)."""

from __future__ import annotations

from pathlib import Path

from .args import parse_dataclass

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym reproduce`` and ``baselines/reproduce_paper.py``."""
    from ..analysis.reproduce import ReproduceConfig, reproduce

    config = parse_dataclass(ReproduceConfig, argv, prog="mt-gym reproduce",
                             description=__doc__ or "")
    figs = reproduce(config)
    print(f"wrote {len(figs)} figures and report.md to {Path(config.out)}")
    return 0
