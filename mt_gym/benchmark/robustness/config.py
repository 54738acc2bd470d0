"""The robustness benchmark's settings and the records its runner and its report share."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...outputs import RESULTS_ROOT, readme_option
from ..config import AGENT_ALGOS, ScoringOptions
from ..exported import EXPORTED_FAMILIES
from .conditions import CONDITION_NAMES, FAMILY_ORDER, Condition, condition

__all__ = ["OUTPUTS", "Result", "RobustnessConfig"]

#: A family of the table, or one agent of an agent family (``ppo-rand-2``) or one exported
#: policy (``jax-ppo-1``).
_CONTROLLER_NAME = re.compile("|".join(
    [re.escape(f) for f in FAMILY_ORDER]
    + [re.escape(f) + r"-\d+" for f in FAMILY_ORDER
       if f.split("-")[0] in AGENT_ALGOS or f in EXPORTED_FAMILIES]))


@dataclass
class ControllerSpec:
    """A controller to evaluate, loaded lazily (an agent is loaded once, for all conditions).

    Attributes
    ----------
    name, family : str
        ``ppo-rand-2`` / ``ppo-rand``, ``lqr`` / ``lqr``, ...
    control_dt : float
    load : callable
        Returns the policy (an object with ``predict``).
    seed : int or None
        Training seed of an agent.
    fingerprint : str
        Identifies the controller's parameters or model files, for the cache key.
    config : mapping or None
        An agent's ``config.yml`` (its budget, for the tables).
    folder : Path or None
        An agent's folder.
    for_condition : callable or None
        Makes the policy for a condition (a controller told what the condition changes, such
        as its delay), instead of ``load``; ``fingerprint`` then identifies the recipe and the
        condition's kwargs in the cache key the rest.
    full_observation : bool
        Whether the policy sees a variant's whole observation (the tracking variant's 8
        entries); otherwise it sees the 6 base ones (:func:`.conditions.base_observation`).
    """

    name: str
    family: str
    control_dt: float
    load: Callable[[], Any]
    seed: int | None = None
    fingerprint: str = ""
    config: Mapping[str, Any] | None = None
    folder: Path | None = None
    for_condition: Callable[[Condition], Any] | None = None
    full_observation: bool = False
    _policy: Any = field(default=None, repr=False)

    def policy(self, condition: Condition | None = None) -> Any:
        """The policy to run under ``condition``: made for it where ``for_condition`` is set,
        else loaded once (by ``load``) for every condition."""
        if self.for_condition is not None and condition is not None:
            return self.for_condition(condition)
        if self._policy is None:
            self._policy = self.load()
        return self._policy


#: The outputs whose presence in out_dir needs ``overwrite`` or ``resume`` (the cache alone
#: is an interrupted run's, which ``resume`` continues).
OUTPUTS = ("robustness.csv", "robustness.md", "summary.json")


@dataclass
class RobustnessConfig(ScoringOptions):
    """Settings of :func:`mt_gym.benchmark.robustness.run_robustness` (the flags of
    ``mt-gym robustness``)."""

    randomized: bool = True
    """also the agents trained on AgonistAntagonistRandomized-v0 ({algo}-rand-{seed})"""
    controllers: tuple[str, ...] = ()
    """only these controllers or families, e.g. pd-1ms lqr ppo-rand (none: all)"""
    conditions: tuple[str, ...] = CONDITION_NAMES
    """conditions to run (the table of mt_gym.benchmark.robustness); several joined by + run
    at once, e.g. tracking+f0m1-x0.5"""
    out_dir: str = f"{RESULTS_ROOT}/robustness"
    """output folder (results/robustness holds the committed outputs)"""
    update_readme: str = readme_option()
    """README whose robustness block is rewritten, and then also {agents_dir}/README.md's
    randomized-agents table ('' to leave both alone)"""
    resume: bool = False
    """reuse the (controller, condition) results of {out_dir}/cache/ whose key matches (and
    rewrite the report there without --overwrite)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        bogus = [c for c in self.controllers if not _CONTROLLER_NAME.fullmatch(c)]
        if bogus:
            raise ValueError(f"controllers: {bogus} name no controller; give families "
                             f"{list(FAMILY_ORDER)} or agents such as ppo-1, ppo-rand-2")
        if not self.conditions:
            raise ValueError("conditions: give at least one")
        for name in self.conditions:
            condition(name)  # refuses an unknown or clashing one, naming it

    def selects(self, name: str, family: str) -> bool:
        """Whether ``--controllers`` selects the controller ``name`` of ``family``."""
        return not self.controllers or name in self.controllers or family in self.controllers


@dataclass
class Result:
    """One controller under one condition: its rows, and whether they came from the cache."""

    spec: ControllerSpec
    condition: Condition
    rows: list[dict[str, Any]]
    wall_time: float
    cached: bool
