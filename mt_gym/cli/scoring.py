"""The flags of the commands that score agents (benchmark, robustness, certify), parsed once."""

from __future__ import annotations

import dataclasses
from typing import TypeVar

from ..benchmark.learned import require_agents_dir
from ..rl.zoo import resolve_agents_dir
from .args import parse_dataclass

__all__ = ["parse_scoring_config"]

T = TypeVar("T")


def parse_scoring_config(cls: type[T], argv: list[str] | None, prog: str, description: str) -> T:
    """:func:`~mt_gym.cli.args.parse_dataclass`, with ``agents_dir`` resolved (``shipped``:
    the agents installed with mt_gym) and refused before any work if it is no folder."""
    config = parse_dataclass(cls, argv, prog=prog, description=description)
    config = dataclasses.replace(config, agents_dir=resolve_agents_dir(config.agents_dir))
    require_agents_dir(config.agents_dir)
    return config
