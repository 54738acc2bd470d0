"""``mt-gym reproduce``: the paper's analysis, Figs. 4-7 and the report, from one command
(:func:`mt_gym.analysis.reproduce.reproduce` computes, :mod:`mt_gym.cli.paper_report` writes)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..outputs import RESULTS_ROOT, ReportOptions
from .args import parse_dataclass

__all__ = ["ReproduceConfig", "main", "run"]

#: The output whose presence marks a folder as holding a reproduction.
REPORT = "report.md"


@dataclass
class ReproduceConfig(ReportOptions):
    """The flags of ``mt-gym reproduce``."""

    out_dir: str = f"{RESULTS_ROOT}/paper"
    """folder for the PNGs and report.md (results/paper holds the committed ones)"""
    quick: bool = False
    """short simulations and coarse sampling (a smoke test)"""


def run(config: ReproduceConfig) -> list[str]:
    """Compute the reproduction and write its outputs; return the figure files."""
    from ..analysis.reproduce import reproduce
    from .paper_report import write_reproduction

    config.refuse_existing([REPORT])
    return write_reproduction(reproduce(config.quick), config.out_dir, config.update_readme)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym reproduce``."""
    config = parse_dataclass(ReproduceConfig, argv, prog="mt-gym reproduce",
                             description=__doc__ or "")
    figs = run(config)
    print(f"wrote {len(figs)} figures and {REPORT} to {Path(config.out_dir)}")
    return 0
