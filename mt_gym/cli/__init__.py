"""The ``mt-gym`` command: one subcommand per job, each a module of :mod:`mt_gym.cli` with
``main(argv)``. The command-line layer is the only one that parses arguments
(:mod:`mt_gym.cli.args`); the libraries take typed config objects. A command that fails prints
one line on stderr (:mod:`mt_gym.cli.errors`) and exits with status 2; ``mt-gym --debug
COMMAND ...`` shows the traceback instead."""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["SUBCOMMANDS", "main"]

#: subcommand -> (module with ``main(argv) -> int``, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("mt_gym.cli.demo", "the paper's case: PD, LQR, an agent and J* side by side (table, plot, GIF)"),
    "reproduce": ("mt_gym.cli.reproduce", "reproduce the paper's analysis and Figs. 4-7"),
    "train": ("mt_gym.cli.train", "train PPO or SAC (zoo hyperparameters) and export the agent"),
    "benchmark": ("mt_gym.cli.benchmark", "score every controller on the held-out benchmark cases"),
    "robustness": ("mt_gym.cli.robustness",
                   "the benchmark's controllers under plant mismatch, noise, delay, a push, tracking"),
    "certify": ("mt_gym.cli.certify",
                "stability certificate of every controller: equilibrium, modes, Lyapunov, region"),
    "bench-env": ("mt_gym.cli.bench_env", "measure env and training speed against Gymnasium's envs"),
    "sweep": ("mt_gym.cli.sweep", "seed grids and hyperparameter searches of training on Ray"),
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym``: dispatch to the subcommand's ``main``."""
    from .. import __version__

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="mt-gym", description="mt_gym's commands; 'mt-gym COMMAND --help' lists a command's flags.")
    parser.add_argument("--version", action="version", version=f"mt-gym {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of a failed command (before COMMAND)")
    debug = bool(argv) and argv[0] == "--debug"
    argv = argv[1:] if debug else argv
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    if argv[0] == "--version":
        parser.parse_args(argv[:1])  # prints the version and exits 0
    command, rest = argv[0], argv[1:]
    if command not in SUBCOMMANDS:
        parser.error(f"unknown command {command!r}; choose from {', '.join(SUBCOMMANDS)}")
    try:
        module = importlib.import_module(SUBCOMMANDS[command][0])
        return int(module.main(rest) or 0)
    except Exception as exc:  # noqa: BLE001 - every failure becomes one line, unless --debug
        if debug:
            raise
        from .errors import EXIT_ERROR, one_line

        print(f"mt-gym {command}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
