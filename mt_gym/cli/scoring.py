"""The flags of the commands that score agents (benchmark, robustness, certify), parsed once."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Protocol, TypeVar

from ..benchmark.learned import require_agents_dir
from ..rl.zoo import resolve_agents_dir
from .args import parse_dataclass

__all__ = []

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    class ScoringConfig(DataclassInstance, Protocol):
        """A command's dataclass config that names an agents folder."""

        agents_dir: str

T = TypeVar("T", bound="ScoringConfig")


def parse_scoring_config(cls: type[T], argv: list[str] | None, prog: str, description: str) -> T:
    """:func:`~mt_gym.cli.args.parse_dataclass`, with ``agents_dir`` resolved (``shipped``:
    the agents installed with mt_gym) and refused before any work if it is no folder."""
    config = parse_dataclass(cls, argv, prog=prog, description=description)
    config = dataclasses.replace(config, agents_dir=resolve_agents_dir(config.agents_dir))
    require_agents_dir(config.agents_dir)
    return config
