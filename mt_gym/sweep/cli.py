"""``mt-gym sweep CONFIG.yaml``: a grid of training runs or a hyperparameter search on Ray.

Examples::

    mt-gym sweep agents/sweeps/example.yaml                   # Ray embedded on this machine
    mt-gym sweep agents/sweeps/example.yaml --address auto    # on a running Ray cluster
    mt-gym sweep agents/sweeps/example.yaml --resume          # continue an interrupted sweep
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field, fields

from ..cli_args import flag_help

__all__ = ["SweepArgs", "parse_args", "main"]


@dataclass
class SweepArgs:
    """Arguments of ``mt-gym sweep`` (``config`` is positional, the others ``--flags``)."""

    config: str = field(default="", metadata=flag_help("the sweep file (YAML)"))
    address: str = field(default="", metadata=flag_help(
        "a running Ray cluster: 'auto' or ray://HOST:10001 ('' starts Ray on this machine)"))
    max_concurrent: int = field(default=0, metadata=flag_help("trials at once (0: as CPUs allow)"))
    resume: bool = field(default=False, metadata=flag_help(
        "continue the sweep of the results folder without rerunning finished trials"))
    results_dir: str = field(default="", metadata=flag_help(
        "results folder ('' takes the sweep file's results_dir)"))
    num_cpus: int = field(default=0, metadata=flag_help("CPUs of a Ray started here (0: all)"))
    dashboard: bool = field(default=True, metadata=flag_help(
        "serve Ray's dashboard when its packages are installed"))
    update_readme: str = field(default="", metadata=flag_help(
        "README whose sweep block is regenerated from the results ('' to skip)"))

    def __post_init__(self) -> None:
        for name in ("max_concurrent", "num_cpus"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")


def parse_args(argv: list[str] | None) -> SweepArgs:
    """Parse the command line into :class:`SweepArgs`."""
    parser = argparse.ArgumentParser(prog="mt-gym sweep", description=__doc__.splitlines()[0])
    defaults = SweepArgs()
    for f in fields(SweepArgs):
        default = getattr(defaults, f.name)
        text = f.metadata["help"]
        if f.name == "config":
            parser.add_argument("config", help=text)
        elif isinstance(default, bool):
            parser.add_argument("--" + f.name.replace("_", "-"), dest=f.name,
                                action=argparse.BooleanOptionalAction, default=default, help=text)
        else:
            parser.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=type(default),
                                default=default, help=f"{text} (default: {default!r})")
    return SweepArgs(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym sweep`` and ``baselines/sweep.py``: 0 when every trial finished
    (or was stopped early by the scheduler), 1 when a trial failed (the others still ran)."""
    from .config import load_sweep
    from .runner import run_sweep

    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    config = load_sweep(args.config, results_dir=args.results_dir or None)
    summary = run_sweep(config, address=args.address or None, max_concurrent=args.max_concurrent,
                        resume=args.resume, num_cpus=args.num_cpus, dashboard=args.dashboard,
                        readme=args.update_readme or None,
                        command=" ".join(["mt-gym", "sweep", *argv]))
    return 1 if summary["failed"] or not summary["n_trials"] else 0
