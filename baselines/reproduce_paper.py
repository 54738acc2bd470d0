"""Reproduce the paper's analysis and Figs. 4-7 (thin wrapper around ``mt-gym reproduce``).

Usage: ``python baselines/reproduce_paper.py [--out results/paper] [--quick]``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
from pathlib import Path

from mt_gym.analysis.reproduce import main as reproduce


@dataclass
class Args:
    out: Path = Path("results/paper")
    """folder for the PNGs and report.md"""
    quick: bool = False
    """short simulations and coarse sampling (smoke test)"""
    readme: Path = Path("README.md")
    """README whose reproduce block is rewritten"""
    no_readme: bool = False
    """leave the README alone"""


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__)
    for f in fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if f.type in (bool, "bool"):
            parser.add_argument(flag, action="store_true")
        else:
            parser.add_argument(flag, type=Path, default=f.default)
    return Args(**vars(parser.parse_args(argv)))


def run(args: Args) -> int:
    argv = ["--out", str(args.out), "--readme", str(args.readme)]
    argv += ["--quick"] * args.quick + ["--no-readme"] * args.no_readme
    return reproduce(argv)


if __name__ == "__main__":
    raise SystemExit(run(parse_args()))
