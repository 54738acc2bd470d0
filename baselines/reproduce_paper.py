"""Reproduce the paper's analysis and Figs. 4-7 (the same code as ``mt-gym reproduce``).

Usage: ``python baselines/reproduce_paper.py [--out-dir results/paper --overwrite] [--quick]``; the typed
:class:`Args` below are the command-line flags.
"""

from __future__ import annotations

import sys

from mt_gym.cli.reproduce import ReproduceConfig as Args
from mt_gym.cli.reproduce import main
from mt_gym.cli.reproduce import run as reproduce

__all__ = ["Args", "main", "run"]


def run(args: Args) -> int:
    """Run the reproduction with ``args``; 0 on success."""
    reproduce(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
