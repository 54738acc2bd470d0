"""Running the robustness benchmark: controller specs, the per-(controller, condition) cache,
and :func:`run_robustness` (the table and the outputs: :mod:`mt_gym.benchmark.robustness`).

A cache entry (``{out_dir}/cache/{controller}__{condition}.json``, written atomically) holds
its key (:func:`_cache_key`: everything its rows depend on), the entry format
(:data:`ENTRY_FORMAT`) and a SHA-256 of its content; with ``--resume`` an entry is reused only
when all three check and it has one row per case. Any other entry (unreadable, cut short,
edited, of an older format or another key) is reported with a warning, recomputed and
replaced; the other entries are unaffected.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...controllers import (
    AccelerationTrackingLQR,
    ActivationCompensated,
    DelayCompensatedLQR,
    IntegralTrackingLQR,
    JerkTrackingLQR,
    PredictedObservation,
    SwitchedLQR,
    TrackingLQR,
)
from ...cost import BenchmarkCost
from ...ids import ENV_ID, RANDOMIZED_ENV_ID
from ...outputs import write_text_atomic
from ..analytic import analytic_controllers
from ..cases import BenchmarkCase, first_cases
from ..episodes import ProgressLog, run_policy
from ..learned import ScoredAgent, agent_control_dt, agent_folder, plant_family
from ..tables import format_number
from .conditions import (
    COMBINE,
    CONDITION_NAMES,
    CONDITIONS,
    FAMILY_ORDER,
    ROBUSTNESS_ANALYTIC,
    Condition,
    base_observation,
    condition,
)
from .config import OUTPUTS, ControllerSpec, Result, RobustnessConfig
from .report import unit_stats, write_outputs

__all__ = ["analytic_specs", "controller_specs", "informed_specs", "run_policy", "run_robustness"]

#: Part of every key: bumped when what a key's rows hold changes.
CACHE_VERSION = 1
#: Layout of an entry: 2 adds ``format`` and ``checksum``.
ENTRY_FORMAT = 2


# -- controllers ---------------------------------------------------------------------------------

def _digest(*parts: bytes | str) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else part)
        h.update(b"\0")
    return h.hexdigest()[:16]


def _agent_spec(agent: ScoredAgent, env_id: str) -> ControllerSpec:
    """An agent of ``env_id`` as a spec, relabelled ``{family}-rand-{seed}`` for the randomised
    plant's; its fingerprint digests its model and normalisation files."""
    cfg = agent.config or {}
    family, seed = plant_family(cfg, env_id == RANDOMIZED_ENV_ID), int(cfg["seed"])
    name = f"{family}-{seed}"
    agent.name = name
    files = agent.files
    blobs = [Path(files[k]).read_bytes() for k in ("model", "vecnormalize")
             if Path(files[k]).is_file()]
    # an agent of the tracking task observes the reference (8 entries; zeros where none)
    full = getattr(agent, "observation_size", 6) > 6
    return ControllerSpec(name, family, agent_control_dt(agent), lambda: agent, seed,
                          _digest(env_id, *blobs), full_observation=full, config=cfg,
                          folder=agent_folder(agent))


def _returning(value: Any) -> Callable[[], Any]:
    """A factory of ``value``, bound now (a comprehension's lambda would bind late)."""
    return lambda: value


def analytic_specs(config: RobustnessConfig) -> list[ControllerSpec]:
    """The analytic controllers of the module docstring that ``config`` selects."""
    specs = [ControllerSpec(name, name, dt, _returning(policy),
                            fingerprint=_digest(repr(policy)))
             for name, policy, dt in analytic_controllers() if name in ROBUSTNESS_ANALYTIC]
    return [s for s in specs if config.selects(s.name, s.family)]


def informed_specs(config: RobustnessConfig) -> list[ControllerSpec]:
    """The switched LQR given the information a condition adds, that ``config`` selects:

    * ``lqr-delay``: :class:`DelayCompensatedLQR` with ``delay`` the condition's
      ``observation_delay``, so the plain LQR (the same actions) where there is no delay;
    * ``lqr-track``: :class:`TrackingLQR` (ramp feed-forward) on the whole observation, so
      under ``tracking`` it sees the reference's entries and elsewhere (6 entries) it is the
      plain LQR;
    * ``lqr-track-accel``: :class:`AccelerationTrackingLQR` the same way, which also feeds
      forward the acceleration of the reference's last two observed rates (a controller that
      remembers its last observation has it);
    * ``lqr-track-jerk``: :class:`JerkTrackingLQR` the same way, with the acceleration and the
      jerk of the last three observed rates (a controller that remembers its last two
      observations has them);
    * ``lqr-track-act``: that one behind :class:`ActivationCompensated` (the activation's
      bilinear term undone), so the compensated LQR where there is no reference;
    * ``lqr-track-pred``: ``lqr-track`` behind :class:`PredictedObservation` over the
      condition's ``observation_delay`` (``lqr-track`` itself where there is none);
    * ``lqr-track-int``: :class:`IntegralTrackingLQR` behind it the same way.

    The cache key's condition kwargs hold the delay; the fingerprints the LQR's design.
    """
    lqr = SwitchedLQR()
    track, accel, jerk = (TrackingLQR(lqr=lqr), AccelerationTrackingLQR(lqr=lqr),
                          JerkTrackingLQR(lqr=lqr))
    act = ActivationCompensated(JerkTrackingLQR(lqr=lqr))
    specs = [
        ControllerSpec("lqr-delay", "lqr-delay", lqr.control_dt,
                       lambda: DelayCompensatedLQR(delay=0, lqr=lqr),
                       fingerprint=_digest("DelayCompensatedLQR(delay=observation_delay)",
                                           repr(lqr)),
                       for_condition=lambda cond: DelayCompensatedLQR(cond.observation_delay,
                                                                      lqr)),
        ControllerSpec("lqr-track", "lqr-track", track.control_dt, lambda: track,
                       fingerprint=_digest(repr(track)), full_observation=True),
        ControllerSpec("lqr-track-accel", "lqr-track-accel", accel.control_dt, lambda: accel,
                       fingerprint=_digest(repr(accel)), full_observation=True),
        ControllerSpec("lqr-track-jerk", "lqr-track-jerk", jerk.control_dt, lambda: jerk,
                       fingerprint=_digest(repr(jerk)), full_observation=True),
        ControllerSpec("lqr-track-act", "lqr-track-act", act.control_dt, lambda: act,
                       fingerprint=_digest(repr(act)), full_observation=True),
        ControllerSpec("lqr-track-pred", "lqr-track-pred", track.control_dt,
                       lambda: PredictedObservation(TrackingLQR(lqr=lqr), delay=0),
                       fingerprint=_digest("PredictedObservation(delay=observation_delay)",
                                           repr(track)),
                       full_observation=True,
                       for_condition=lambda cond: PredictedObservation(
                           TrackingLQR(lqr=lqr), cond.observation_delay)),
        ControllerSpec("lqr-track-int", "lqr-track-int", track.control_dt,
                       lambda: PredictedObservation(IntegralTrackingLQR(lqr=lqr), delay=0),
                       fingerprint=_digest("PredictedObservation(delay=observation_delay)",
                                           repr(IntegralTrackingLQR(lqr=lqr))),
                       full_observation=True,
                       for_condition=lambda cond: PredictedObservation(
                           IntegralTrackingLQR(lqr=lqr), cond.observation_delay)),
    ]
    return [s for s in specs if config.selects(s.name, s.family)]


def controller_specs(config: RobustnessConfig,
                     agents: Mapping[str, Sequence[ScoredAgent]] | None = None,
                     ) -> list[ControllerSpec]:
    """The controllers of the module docstring that ``config`` selects, in table order:
    the analytic controllers, the informed LQRs (:func:`informed_specs`), then the ``agents`` given per
    env id (``AgonistAntagonist-v0`` and ``AgonistAntagonistRandomized-v0``), by family then
    seed."""
    agent_specs = [_agent_spec(agent, env_id) for env_id, group in (agents or {}).items()
                   for agent in group]
    agent_specs = [s for s in agent_specs if config.selects(s.name, s.family)]
    order = {f: i for i, f in enumerate(FAMILY_ORDER)}
    agent_specs.sort(key=lambda s: (order.get(s.family, len(order)), s.seed or 0))
    specs = analytic_specs(config) + informed_specs(config) + agent_specs
    unmatched = [c for c in config.controllers
                 if not any(c in (s.name, s.family) for s in specs)]
    if unmatched:
        raise ValueError(f"controllers: no controller {unmatched} among those found "
                         f"({[s.name for s in specs]}; agents from --agents-dir "
                         f"{config.agents_dir!r})")
    return specs


# -- running and caching -------------------------------------------------------------------------

def _cases_digest(cases: list[BenchmarkCase]) -> str:
    return _digest(*(c.name for c in cases), *(np.asarray(c.state, np.float64).tobytes()
                                               for c in cases))


def _cache_key(spec: ControllerSpec, cond: Condition, cases: list[BenchmarkCase],
               cost: BenchmarkCost) -> dict[str, Any]:
    return {"version": CACHE_VERSION, "controller": spec.name, "family": spec.family,
            "seed": spec.seed, "fingerprint": spec.fingerprint, "control_dt": spec.control_dt,
            "env_id": ENV_ID, "condition": cond.name, "env_kwargs": cond.key(),
            "cases": _cases_digest(cases), "n_cases": len(cases), "episode_seeds": "index",
            "cost": repr(cost)}


def _cache_path(out_dir: Path, spec: ControllerSpec, cond: Condition) -> Path:
    return out_dir / "cache" / f"{spec.name}__{cond.name}.json"


def _entry_checksum(entry: dict[str, Any]) -> str:
    body = {k: v for k, v in entry.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _make_entry(key: dict[str, Any], unit: dict[str, Any]) -> dict[str, Any]:
    entry = {"key": key, "format": ENTRY_FORMAT, **unit}
    entry["checksum"] = _entry_checksum(entry)
    return entry


def _entry_problem(entry: Any, key: dict[str, Any]) -> str:
    """'' when ``entry`` is a sound cache entry for ``key``, else what is wrong with it."""
    if not isinstance(entry, dict):
        return "not a mapping"
    if entry.get("format") != ENTRY_FORMAT:
        return f"format {entry.get('format', 1)!r}, expected {ENTRY_FORMAT}"
    if entry.get("checksum") != _entry_checksum(entry):
        return "checksum mismatch (content edited or damaged)"
    if entry.get("key") != key:
        return "another key (controller, condition, cases or cost changed)"
    rows = entry.get("rows")
    if not isinstance(rows, list) or len(rows) != key["n_cases"] \
            or "wall_time_s" not in entry:
        return f"{len(rows) if isinstance(rows, list) else 'no'} rows for {key['n_cases']} cases"
    return ""


def _load_cached(path: Path, key: dict[str, Any]) -> dict[str, Any] | None:
    """The sound entry at ``path`` for ``key``, or ``None``: absent, or bad (reported)."""
    if not path.exists():
        return None
    entry: Any = None
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        problem = f"unreadable ({type(exc).__name__}: {exc})"
    else:
        problem = _entry_problem(entry, key)
    if problem:
        warnings.warn(f"robustness cache: {path}: {problem}; recomputing and replacing it",
                      stacklevel=2)
        return None
    return entry


def _run_unit(spec: ControllerSpec, cond: Condition, cases: list[BenchmarkCase],
              cost: BenchmarkCost) -> dict[str, Any]:
    """One controller under one condition on every case: the cache entry's ``rows``."""
    run = run_policy(spec.name, spec.family, spec.policy(cond), spec.control_dt, cases, cost,
                     seed=spec.seed, env_kwargs=cond.env_kwargs,
                     wrapper=None if spec.full_observation else base_observation,
                     episode_seeds=list(range(len(cases))), keep_trajectories=False)
    return {"rows": run.rows, "wall_time_s": run.wall_time}


# -- entry points --------------------------------------------------------------------------------

def runs_under(spec: ControllerSpec, cond: Condition) -> bool:
    """Whether ``spec`` runs under ``cond``: every controller under every single condition;
    under a combined condition with a moving target, only those that observe the reference
    (blind to it, the others already fail to track under ``tracking`` alone)."""
    return not (COMBINE in cond.name and "reference" in cond.env_kwargs
                and not spec.full_observation)


def run_robustness(config: RobustnessConfig,
                   agents: Mapping[str, Sequence[ScoredAgent]] | None = None) -> dict[str, Any]:
    """Run every selected controller under every selected condition and write the outputs.

    Parameters
    ----------
    config : RobustnessConfig
    agents : mapping, optional
        Env id -> its trained agents (:func:`mt_gym.rl.loading.robustness_agents`), as in
        :func:`mt_gym.benchmark.run_benchmark`.

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    if not config.resume:
        config.refuse_existing(OUTPUTS)
    cost, log = BenchmarkCost(), ProgressLog(config.progress)
    cases = first_cases(config.n_random, config.seed, config.max_cases)
    # the table's in its order, then the combined ones in the order given
    conditions = [CONDITIONS[n] for n in CONDITION_NAMES if n in set(config.conditions)] + [
        condition(n) for n in dict.fromkeys(config.conditions) if n not in CONDITIONS]
    out = Path(config.out_dir)

    specs = controller_specs(config, agents)
    log(f"{len(specs)} controllers x {len(conditions)} conditions x {len(cases)} cases")
    results: list[Result] = []
    for spec in specs:
        for cond in conditions:
            if not runs_under(spec, cond):
                continue
            key = _cache_key(spec, cond, cases, cost)
            path = _cache_path(out, spec, cond)
            entry = _load_cached(path, key) if config.resume else None
            cached = entry is not None
            if entry is None:
                entry = _make_entry(key, _run_unit(spec, cond, cases, cost))
                write_text_atomic(path, json.dumps(entry))
            results.append(Result(spec, cond, entry["rows"], float(entry["wall_time_s"]),
                                   cached))
            st = unit_stats(entry["rows"])
            log(f"{spec.name} x {cond.name}: success {st.get('success_rate', math.nan):.2f}, "
                f"mean J {format_number(st.get('J_mean'))}" + (" (cached)" if cached else ""))
    summary = write_outputs(results, cases, conditions, cost, config,
                            wall_time=log.elapsed())
    log(f"outputs written to {out}")
    return summary
