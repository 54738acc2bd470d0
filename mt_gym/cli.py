"""The ``mt-gym`` command: one subcommand per job, each a module with ``main(argv)``."""

from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand -> (module with ``main(argv) -> int``, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("mt_gym.demo", "roll out the paper's PD, print metrics, write a plot and a GIF"),
    "reproduce": ("mt_gym.analysis.reproduce", "reproduce the paper's analysis and Figs. 4-7"),
    "train": ("mt_gym.rl.training", "train PPO or SAC (zoo hyperparameters) and export the agent"),
    "benchmark": ("mt_gym.rl.benchmark", "score every controller on the held-out benchmark cases"),
    "robustness": ("mt_gym.rl.robustness",
                   "the benchmark's controllers under plant mismatch, noise, delay, a push, tracking"),
    "bench-env": ("mt_gym.speed", "measure env and training speed against Gymnasium's envs"),
    "sweep": ("mt_gym.sweep.cli", "seed grids and hyperparameter searches of training on Ray"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="mt-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in SUBCOMMANDS:
        parser.error(f"unknown command {command!r}; choose from {', '.join(SUBCOMMANDS)}")
    module = importlib.import_module(SUBCOMMANDS[command][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
