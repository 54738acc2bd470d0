"""``mt-gym train``: train PPO or SAC with the zoo hyperparameters and export the agent
(:mod:`mt_gym.rl.training`)."""

from __future__ import annotations

import sys

from ..rl.training import TrainConfig
from .args import parse_dataclass

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym train``."""
    from ..rl.training import train
    from ..rl.zoo import agent_dir

    argv = sys.argv[1:] if argv is None else argv
    config = parse_dataclass(TrainConfig, argv, prog="mt-gym train",
                             description=__doc__ or "")
    run_dir = train(config, command=" ".join(["mt-gym", "train", *argv]))
    print(f"run folder: {run_dir}")
    if config.out_dir:
        print(f"agent: {agent_dir(config.out_dir, config.algo, config.env_id, config.seed)}")
    return 0
