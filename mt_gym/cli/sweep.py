"""``mt-gym sweep CONFIG.yaml``: a grid of training runs or a hyperparameter search on Ray.

Examples::

    mt-gym sweep agents/sweeps/example.yaml                   # Ray embedded on this machine
    mt-gym sweep agents/sweeps/example.yaml --address auto    # on a running Ray cluster
    mt-gym sweep agents/sweeps/example.yaml --resume          # continue an interrupted sweep
    mt-gym sweep agents/sweeps/example.yaml --overwrite       # start it over
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from ..checks import require_non_negative_int
from ..outputs import ReportOptions, readme_option
from .args import parse_dataclass, positional

__all__ = ["SweepFlags", "main"]


@dataclass
class SweepFlags(ReportOptions):
    """The arguments of ``mt-gym sweep`` (``config`` positional, the others ``--flags``); the
    sweep itself is configured by its file (:class:`mt_gym.sweep.config.SweepConfig`)."""

    config: str = positional()
    """the sweep file (YAML)"""
    address: str = ""
    """a running Ray cluster: 'auto' or ray://HOST:10001 ('' starts Ray on this machine)"""
    max_concurrent: int = 0
    """trials at once (0: as CPUs allow)"""
    resume: bool = False
    """continue the sweep of the results folder without rerunning finished trials"""
    out_dir: str = ""
    """results folder ('' takes the sweep file's results_dir, else mt_gym-results/sweeps/{name})"""
    overwrite: bool = False
    """start over a sweep whose trials the results folder holds (their records are deleted)"""
    num_cpus: int = 0
    """CPUs of a Ray started here (0: all)"""
    dashboard: bool = True
    """serve Ray's dashboard when its packages are installed"""
    update_readme: str = readme_option()
    """README whose sweep block is regenerated from the results ('' to skip)"""

    def __post_init__(self) -> None:
        for name in ("max_concurrent", "num_cpus"):
            require_non_negative_int(name, getattr(self, name))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym sweep``: 0 when every trial finished
    (or was stopped early by the scheduler), 1 when a trial failed (the others still ran)."""
    from ..sweep.config import load_sweep
    from ..sweep.runner import run_sweep

    argv = sys.argv[1:] if argv is None else argv
    args = parse_dataclass(SweepFlags, argv, prog="mt-gym sweep",
                           description=__doc__ or "")
    config = load_sweep(args.config, results_dir=args.out_dir or None)
    summary = run_sweep(config, address=args.address or None, max_concurrent=args.max_concurrent,
                        resume=args.resume, num_cpus=args.num_cpus, dashboard=args.dashboard,
                        readme=args.update_readme or None,
                        command=" ".join(["mt-gym", "sweep", *argv]), overwrite=args.overwrite)
    return 1 if summary["failed"] or not summary["n_trials"] else 0
