"""The robustness benchmark's conditions (the table of :mod:`mt_gym.benchmark.robustness`), its
controller families, and the wrapper that shows 6-entry controllers a variant's observation."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ...variants import Disturbance, Fixed, ParameterRandomization, SineReference
from ..learned import AGENT_FAMILIES, RANDOMIZED_SUFFIX

__all__ = ["Condition", "CONDITIONS", "base_observation", "condition", "BaseObservation",
           "CONDITION_NAMES", "TRACKING_COMBINED"]

#: The benchmark's analytic controllers run here (the PD at 10 ms diverges on the nominal task already).
ROBUSTNESS_ANALYTIC = ("pd-1ms", "lqr")
#: The LQR given what a condition adds (:func:`mt_gym.benchmark.robustness.run.informed_specs`):
#: a predictor over the condition's observation delay, and the reference's feed-forward (of
#: the observed ``(r, ṙ)``, and also of the acceleration their last increment shows, and of the
#: acceleration and jerk their last two show; that one with the activation compensated; the
#: ramp tracker behind the predictor; that one with integral action).
INFORMED_CONTROLLERS = ("lqr-delay", "lqr-track", "lqr-track-accel", "lqr-track-jerk",
                        "lqr-track-act", "lqr-track-pred", "lqr-track-int")
#: Every analytic family (none of them is trained).
ANALYTIC_FAMILIES = (*ROBUSTNESS_ANALYTIC, *INFORMED_CONTROLLERS)
_SUFFIX, _ADDED, _LABEL_ADDED = RANDOMIZED_SUFFIX
#: What each family is, listed under the tables. The informed LQRs act as the plain LQR where
#: the condition gives them nothing to use (no delay, no reference); the report says so once.
DEFINITIONS = {
    "pd-1ms": "the paper's switched tanh-PD law, eqs. (15)-(17), with mt_gym's gains (the "
              "paper's gain table is missing from its text), at 1 ms",
    "lqr": "switched full-state LQR on the signed excitation u1 - u2",
    "lqr-delay": "the switched LQR behind a predictor over the condition's observation delay",
    "lqr-track": "the switched LQR with the reference's feed-forward, on the tracking "
                 "observation's 8 entries",
    "lqr-track-accel": "`lqr-track` with the acceleration's feed-forward, the acceleration "
                       "estimated from the last two observed rates of the reference",
    "lqr-track-jerk": "`lqr-track` with the acceleration and the jerk fed forward, both "
                      "estimated from the last three observed rates",
    "lqr-track-act": "`lqr-track-jerk` with the activation's bilinear term undone (its "
                     "excitations scaled by c3 / (c3 - c2 a) at the observed activations); "
                     "where there is no reference, the LQR so compensated",
    "lqr-track-pred": "`lqr-track` behind a predictor over the condition's observation delay "
                      "(the plant replayed through the exact step, the reference moved on as a "
                      "ramp at its observed rate)",
    "lqr-track-int": "`lqr-track-pred` with integral action on the error (anti-windup: no "
                     "integration while saturated deeper, nor beyond 2 mm of error); where there "
                     "is no reference, the LQR with that integral action",
    **{name: text for family, (_, definition) in AGENT_FAMILIES.items()
       for name, text in ((family, definition), (family + _SUFFIX, definition + _ADDED))},
    "ppo": "PPO (stable-baselines3) on the plain observation",
    "ppo-rand": "PPO (stable-baselines3) on the plain observation, randomised plant",
    "sac": "SAC (stable-baselines3) on the plain observation",
    "sac-rand": "SAC (stable-baselines3) on the plain observation, randomised plant",
}
_SHORT = {"pd-1ms": "tanh-PD, mt_gym gains, 1 ms", "lqr": "switched LQR",
          "lqr-delay": "LQR + delay predictor", "lqr-track": "tracking LQR, ramp FF",
          "lqr-track-accel": "tracking LQR, acceleration FF",
          "lqr-track-jerk": "tracking LQR, jerk FF",
          "lqr-track-act": "tracking LQR, activation comp.",
          "lqr-track-pred": "tracking LQR + delay predictor",
          "lqr-track-int": "tracking LQR + integral, pred.",
          **{family: label for family, (label, _) in AGENT_FAMILIES.items()}}
#: Display labels (at most about 30 characters, and a suffix for the randomised plant).
LABELS = {name: label for family, label in _SHORT.items()
          for name, label in ((family, label), (family + _SUFFIX, label + _LABEL_ADDED))
          if name in DEFINITIONS}
#: Table order: the analytic families, then each trained family and its randomised-plant one.
FAMILY_ORDER = tuple(LABELS)


@dataclass(frozen=True)
class Condition:
    """One test condition: keyword arguments of ``AgonistAntagonist-v0`` (module docstring).

    Attributes
    ----------
    name : str
        Short name (a csv value, a ``--conditions`` choice, part of a cache file name).
    env_kwargs : dict
        Passed to ``gym.make`` besides ``control_dt``, ``horizon`` and ``max_episode_steps``.
    description : str
        What changes, for the tables.
    """

    name: str
    env_kwargs: dict[str, Any]
    description: str

    def kwargs_text(self) -> str:
        """The env kwargs as short Python source (``{}`` for none; fields at their defaults
        left out), for the tables."""
        if not self.env_kwargs:
            return "{}"
        return ", ".join(f"{k}={_source(v)}" for k, v in self.env_kwargs.items())

    @property
    def observation_delay(self) -> int:
        """The condition's ``observation_delay`` [control periods] (0 where it sets none)."""
        return int(self.env_kwargs.get("observation_delay", 0))

    def key(self) -> str:
        """The env kwargs in full (``repr``), for the cache key."""
        return repr(sorted(self.env_kwargs.items()))


def _source(value: Any) -> str:
    """``value`` as Python source: a fixed mismatch as ``ParameterRandomization.mismatch(...)``,
    another dataclass with the fields that differ from their defaults, the rest by ``repr``."""
    if not dataclasses.is_dataclass(value) or isinstance(value, type):
        return repr(value)
    changed = []
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        has_default = f.default is not dataclasses.MISSING
        if not has_default or v != f.default:
            changed.append((f.name, v))
    if isinstance(value, ParameterRandomization):
        given = [(f.name, getattr(value, f.name)) for f in dataclasses.fields(value)
                 if f.name != "muscles" and getattr(value, f.name) is not None]
        if all(isinstance(v, Fixed) for _, v in given):
            args = [f"{k}={v.value!r}" for k, v in given]
            if value.muscles != (1, 2):
                args.append(f"muscles={value.muscles!r}")
            return f"ParameterRandomization.mismatch({', '.join(args)})"
    return f"{type(value).__name__}({', '.join(f'{k}={v!r}' for k, v in changed)})"


_mismatch = ParameterRandomization.mismatch
#: The conditions of the module docstring, in table order.
CONDITIONS: dict[str, Condition] = {c.name: c for c in (
    Condition("nominal", {}, "the benchmark's task"),
    Condition("mass-x2", {"randomization": _mismatch(mass=2.0)}, "mass x 2 (7.6 kg)"),
    Condition("f0m1-x0.5", {"randomization": _mismatch(max_isometric_force=0.5, muscles=(1,))},
              "F0M x 0.5, muscle 1"),
    Condition("f0m-x0.5", {"randomization": _mismatch(max_isometric_force=0.5)},
              "F0M x 0.5, both muscles"),
    Condition("tau-x1.5", {"randomization": _mismatch(activation_time=1.5,
                                                      deactivation_time=1.5)},
              "τact, τdact x 1.5"),
    Condition("noise", {"observation_noise": 0.003},
              "sensor noise σ = 0.003 (0.4 mm, 3 mm/s, 0.3 N)"),
    Condition("delay", {"observation_delay": 1}, "observation delayed one control period"),
    Condition("push", {"disturbance": Disturbance("impulse", magnitude=0.5, start=1.5)},
              "0.5 N s push at 1.5 s"),
    Condition("tracking", {"reference": SineReference(amplitude=0.02, frequency=0.25)},
              "tracking 0.02 sin(π t / 2) m"),
)}
#: The names of :data:`CONDITIONS`, in their order.
CONDITION_NAMES: tuple[str, ...] = tuple(CONDITIONS)
#: The conditions that change the plant, over which the randomised agents are summarised.
MISMATCH_CONDITIONS = ("mass-x2", "f0m1-x0.5", "f0m-x0.5", "tau-x1.5")
#: Joins the conditions of a combined one: ``tracking+f0m1-x0.5``.
COMBINE = "+"
#: The moving target together with each mismatch, the noise and the delay: tracking where the
#: model is wrong or the sensing imperfect (a table of their own in the report; the committed
#: study is ``results/robustness/tracking``).
TRACKING_COMBINED = tuple(f"tracking{COMBINE}{c}" for c in
                          ("mass-x2", "f0m1-x0.5", "f0m-x0.5", "tau-x1.5", "noise", "delay"))


def condition(name: str) -> Condition:
    """The condition ``name``: one of :data:`CONDITIONS`, or several of them joined by ``+``
    (``tracking+f0m1-x0.5``: the sine to track with muscle 1 weakened), whose env kwargs are
    the union of theirs and whose description joins theirs.

    Raises
    ------
    ValueError
        If a part names no condition or is ``nominal`` (it adds nothing), or if two parts set
        the same env keyword (two mismatches are one ``randomization`` each: not combinable).
    """
    if name in CONDITIONS:
        return CONDITIONS[name]
    parts = name.split(COMBINE)
    bad = [p for p in parts if p not in CONDITIONS or p == "nominal"]
    if len(parts) < 2 or bad:
        raise ValueError(f"conditions: {name!r} names no condition; choose from "
                         f"{list(CONDITIONS)}, or join several (not nominal) with '{COMBINE}' "
                         "(e.g. tracking+f0m1-x0.5)")
    kwargs: dict[str, Any] = {}
    for part in parts:
        clash = sorted(set(kwargs) & set(CONDITIONS[part].env_kwargs))
        if clash:
            raise ValueError(f"conditions: {name!r} sets {clash} twice (again in {part!r}); "
                             "combine conditions that change different things, e.g. "
                             "tracking+f0m1-x0.5")
        kwargs.update(CONDITIONS[part].env_kwargs)
    return Condition(name, kwargs, "; ".join(CONDITIONS[p].description for p in parts))


class BaseObservation(gym.ObservationWrapper):
    """The six base entries ``obs[..., :6]`` of a variant's observation (the tracking variant
    appends the reference's two), for controllers and agents made for the 6-entry task."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        assert isinstance(space, gym.spaces.Box)
        self.observation_space = gym.spaces.Box(space.low[..., :6], space.high[..., :6],
                                                dtype=space.dtype)

    def observation(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return observation[..., :6]


def base_observation(env: gym.Env) -> gym.Env:
    """``env`` wrapped in :class:`BaseObservation` if its observations have more than 6 entries,
    else ``env`` itself."""
    shape = env.observation_space.shape
    return BaseObservation(env) if shape is not None and shape[-1] > 6 else env
