"""The flags of the commands that score agents (benchmark, robustness, certify), parsed once,
and the exported policies they score beside the agents, loaded once."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from ..benchmark.exported import ExportedPolicy, load_policies
from ..benchmark.learned import require_agents_dir
from ..ids import ENV_ID
from ..rl.zoo import resolve_agents_dir
from .args import parse_dataclass

__all__ = ["parse_scoring_config", "scored_policies", "with_policies"]

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    class ScoringConfig(DataclassInstance, Protocol):
        """A command's dataclass config that names an agents folder."""

        agents_dir: str

T = TypeVar("T", bound="ScoringConfig")


def parse_scoring_config(cls: type[T], argv: list[str] | None, prog: str, description: str) -> T:
    """:func:`~mt_gym.cli.args.parse_dataclass`, with ``agents_dir`` resolved (``shipped``:
    the agents installed with mt_gym) and refused before any work if it is no folder.

    ``--agents-dir ''`` scores the analytic controllers only: without ``--policies`` on the
    command line it also leaves out the default exported policies (a config without
    ``policies`` keeps them)."""
    config = parse_dataclass(cls, argv, prog=prog, description=description)
    config = dataclasses.replace(config, agents_dir=resolve_agents_dir(config.agents_dir))
    require_agents_dir(config.agents_dir)
    args = sys.argv[1:] if argv is None else argv
    given = any(a == "--policies" or a.startswith("--policies=") for a in args)
    if not config.agents_dir and not given and hasattr(config, "policies"):
        config = dataclasses.replace(config, policies=())
    return config


def scored_policies(patterns: Sequence[str]) -> list[ExportedPolicy]:
    """The exported policies of ``--policies`` (:func:`mt_gym.benchmark.exported.load_policies`);
    patterns that match nothing are said on stderr (their rows are absent)."""
    policies = load_policies(tuple(patterns))
    if patterns and not policies:
        print(f"no exported policy matches --policies {' '.join(patterns)} from the working "
              "directory: no rows for them", file=sys.stderr)
    return policies


def with_policies(agents: dict[str, list[Any]], patterns: Sequence[str]) -> dict[str, list[Any]]:
    """The robustness run's and certification's agents per env id, with the exported policies
    of ``patterns`` added to the nominal env's (they were trained on it)."""
    policies = scored_policies(patterns)
    if policies:
        agents = {**agents, ENV_ID: [*agents.get(ENV_ID, []), *policies]}
    return agents
