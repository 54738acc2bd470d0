"""``mt-gym robustness``: the benchmark's controllers under plant mismatch, imperfect sensing, a
push and a moving target.

Every controller of :mod:`mt_gym.rl.benchmark` except the optimal bound and the PD at 10 ms
(``pd-1ms``, ``lqr``, ``ppo-{seed}``, ``sac-{seed}``) and the agents trained on the randomised
plant (``ppo-rand-{seed}``, ``sac-rand-{seed}``, from
``{agents_dir}/{algo}/AgonistAntagonistRandomized-v0_{seed}/``) runs from every benchmark case
under each condition below: ``gym.make("AgonistAntagonist-v0", **env_kwargs)`` at the
controller's own control period (PD 1 ms, LQR 10 ms, an agent its config's ``control_dt``),
horizon 3 s, ``max_episode_steps = horizon / dt``, through :func:`mt_gym.evaluation.rollout`
(:func:`mt_gym.rl.benchmark.run_policy`), scored by :class:`mt_gym.cost.BenchmarkCost` and
:func:`mt_gym.rl.metrics.episode_metrics` (success: not terminated and ``|x̃1| < 1 mm`` over the
last 0.5 s).

=============  ==================================================================================
condition      env kwargs (``gym.make`` keywords); what changes
=============  ==================================================================================
``nominal``    ``{}``: the benchmark's task
``mass-x2``    ``randomization=ParameterRandomization.mismatch(mass=2.0)``: ``M`` = 7.6 kg, not 3.8
``f0m1-x0.5``  ``randomization=ParameterRandomization.mismatch(max_isometric_force=0.5,
               muscles=(1,))``: ``F0M`` of muscle 1 halved (a weak agonist, an asymmetric pair)
``f0m-x0.5``   ``randomization=ParameterRandomization.mismatch(max_isometric_force=0.5)``:
               ``F0M`` of both muscles halved
``tau-x1.5``   ``randomization=ParameterRandomization.mismatch(activation_time=1.5,
               deactivation_time=1.5)``: ``τact``, ``τdact`` x 1.5 (slower activation)
``noise``      ``observation_noise=0.003``: N(0, σ²) per sample on each of the six sensors, in
               observation units (0.4 mm, 3 mm/s, 0.3 N, 0.003 of activation)
``delay``      ``observation_delay=1``: observations one control period old (1 ms for the PD,
               10 ms for the others)
``push``       ``disturbance=Disturbance("impulse", magnitude=0.5, start=1.5)``: a 0.5 N s push
               at 1.5 s, ``x2`` jumps by 0.13 m/s (1 s left to settle before the success window)
``tracking``   ``reference=SineReference(amplitude=0.02, frequency=0.25)``: the target moves,
               ``xd + 0.02 sin(π t / 2)`` m; ``x̃1``, ``J`` and success are relative to it
=============  ==================================================================================

The mismatches change the plant, not the observation scaling (which stays the nominal one the
controllers were designed or trained on). Under ``tracking`` the observation has 8 entries; the
controllers get its 6 base ones through :class:`BaseObservation` (they are blind to the
reference's own entries, but ``x̃1`` is measured from the moving target).

Reproducibility: the reset of case ``k`` (its index in the case list) is seeded with ``k`` under
every condition and for every controller, so the noisy condition draws the same noise stream for
a case whatever runs before it (and the first ``N`` cases of ``--max-cases N`` give the first
``N`` rows of the full run).

Outputs in ``out_dir`` (each written atomically): ``robustness.csv`` (one row per controller x
condition x case), ``robustness.md`` and ``summary.json`` (success rate and mean ``J`` per
controller and condition, and per family: the mean over seeds), ``robustness.png`` (heatmaps
of both), and the README block between ``<!-- robustness:start -->`` and
``<!-- robustness:end -->``. Each (controller, condition) result is also written to
``{out_dir}/cache/{controller}__{condition}.json`` as soon as it is done; ``--resume`` reuses
those whose key (controller and its parameters or model files, condition, control period, cases,
episode seeds, cost) matches, and recomputes the rest.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..cli_args import flag_help, parse_dataclass
from ..controllers import SwitchedLQR, SwitchedTanhPD
from ..cost import BenchmarkCost
from ..io import write_text_atomic
from ..variants import Disturbance, Fixed, ParameterRandomization, SineReference
from . import ENV_ID
from .benchmark import agent_control_dt, find_agents, run_policy
from .cases import BENCHMARK_SEED, BenchmarkCase, first_cases

__all__ = ["Condition", "CONDITIONS", "CONDITION_NAMES", "RANDOMIZED_ENV_ID", "BaseObservation",
           "base_observation", "ControllerSpec", "RobustnessArgs", "run_robustness", "main",
           "FAMILY_ORDER"]

RANDOMIZED_ENV_ID = "AgonistAntagonistRandomized-v0"
FAMILY_ORDER = ("pd-1ms", "lqr", "ppo", "ppo-rand", "sac", "sac-rand")
LABELS = {"pd-1ms": "paper's PD, 1 ms", "lqr": "switched LQR", "ppo": "PPO",
           "ppo-rand": "PPO, randomised plant", "sac": "SAC", "sac-rand": "SAC, randomised plant"}
CACHE_VERSION = 1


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
CONDITION_NAMES: tuple[str, ...] = tuple(CONDITIONS)
#: The conditions that change the plant, over which the randomised agents are summarised.
MISMATCH_CONDITIONS = ("mass-x2", "f0m1-x0.5", "f0m-x0.5", "tau-x1.5")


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
    """

    name: str
    family: str
    control_dt: float
    load: Callable[[], Any]
    seed: int | None = None
    fingerprint: str = ""
    _policy: Any = field(default=None, repr=False)

    def policy(self) -> Any:
        if self._policy is None:
            self._policy = self.load()
        return self._policy


@dataclass
class RobustnessArgs:
    """Arguments of the robustness benchmark (each field is a ``--flag``)."""

    agents_dir: str = field(default="agents", metadata=flag_help(
        "folder with {algo}/{env}_{seed}/ agents ('' for none)"))
    algos: tuple[str, ...] = field(default=("ppo", "sac"), metadata=flag_help("agent algorithms"))
    randomized: bool = field(default=True, metadata=flag_help(
        f"also the agents trained on {RANDOMIZED_ENV_ID} ({{algo}}-rand-{{seed}})"))
    controllers: tuple[str, ...] = field(default=(), metadata=flag_help(
        "only these controllers or families, e.g. pd-1ms lqr ppo-rand (none: all)"))
    conditions: tuple[str, ...] = field(default=CONDITION_NAMES, metadata=flag_help(
        "conditions to run (module docstring)"))
    out_dir: str = field(default="results/robustness", metadata=flag_help("output folder"))
    readme: str = field(default="README.md", metadata=flag_help(
        "README whose robustness block is rewritten ('' to skip)"))
    n_random: int = field(default=39, metadata=flag_help("random cases (besides the 21 fixed)"))
    seed: int = field(default=BENCHMARK_SEED, metadata=flag_help("seed of the random cases"))
    max_cases: int = field(default=0, metadata=flag_help("use only the first N cases (0: all)"))
    resume: bool = field(default=False, metadata=flag_help(
        "reuse the (controller, condition) results of {out_dir}/cache/ whose key matches"))
    progress: bool = field(default=True, metadata=flag_help("show progress"))
    threads: int = field(default=1, metadata=flag_help("torch CPU threads"))

    def __post_init__(self) -> None:
        for name in ("n_random", "max_cases"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if not self.conditions:
            raise ValueError("conditions: give at least one")
        unknown = [c for c in self.conditions if c not in CONDITIONS]
        if unknown:
            raise ValueError(f"unknown conditions {unknown}; choose from {list(CONDITIONS)}")


# -- controllers ---------------------------------------------------------------------------------

def _digest(*parts: bytes | str) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else part)
        h.update(b"\0")
    return h.hexdigest()[:16]


def _agent_spec(folder: Path, env_id: str, rand: bool) -> ControllerSpec:
    from .agent import agent_files, load_agent

    files = agent_files(folder, env_id)
    agent = load_agent(folder, env_id)
    cfg = agent.config or {}
    algo, seed = str(cfg["algo"]), int(cfg["seed"])
    family = f"{algo}-rand" if rand else algo
    name = f"{family}-{seed}"
    agent.name = name
    blobs = [files[k].read_bytes() for k in ("model", "vecnormalize") if files[k].is_file()]
    return ControllerSpec(name, family, agent_control_dt(agent), lambda: agent, seed,
                          _digest(env_id, *blobs))


def controller_specs(args: RobustnessArgs) -> list[ControllerSpec]:
    """The controllers of the module docstring that ``args`` selects, in table order."""
    pd, lqr = SwitchedTanhPD(), SwitchedLQR()
    specs = [ControllerSpec("pd-1ms", "pd-1ms", pd.control_dt, lambda: pd,
                            fingerprint=_digest(repr(pd))),
             ControllerSpec("lqr", "lqr", lqr.control_dt, lambda: lqr,
                            fingerprint=_digest(repr(lqr)))]
    wanted = set(args.controllers)

    def selected(name: str, family: str) -> bool:
        return not wanted or name in wanted or family in wanted

    specs = [s for s in specs if selected(s.name, s.family)]
    if not args.agents_dir:
        return specs
    envs = [(ENV_ID, False)] + ([(RANDOMIZED_ENV_ID, True)] if args.randomized else [])
    agent_specs: list[ControllerSpec] = []
    for env_id, rand in envs:
        for algo in args.algos:
            family = f"{algo}-rand" if rand else algo
            for folder in find_agents(args.agents_dir, (algo,), env_id):
                seed_text = folder.name.rsplit("_", 1)[1]
                if not selected(f"{family}-{seed_text}", family):
                    continue
                try:
                    agent_specs.append(_agent_spec(folder, env_id, rand))
                except (ValueError, OSError, KeyError) as exc:  # e.g. an agent still exporting
                    warnings.warn(f"skipping agent {folder}: {exc!r}", stacklevel=2)
    order = {f: i for i, f in enumerate(FAMILY_ORDER)}
    agent_specs.sort(key=lambda s: (order.get(s.family, len(order)), s.seed or 0))
    return specs + agent_specs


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


def _load_cached(path: Path, key: dict[str, Any]) -> dict[str, Any] | None:
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return entry if isinstance(entry, dict) and entry.get("key") == key else None


def _run_unit(spec: ControllerSpec, cond: Condition, cases: list[BenchmarkCase],
              cost: BenchmarkCost) -> dict[str, Any]:
    """One controller under one condition on every case: the cache entry's ``rows``."""
    run = run_policy(spec.name, spec.family, spec.policy(), spec.control_dt, cases, cost,
                     seed=spec.seed, env_kwargs=cond.env_kwargs, wrapper=base_observation,
                     episode_seeds=list(range(len(cases))), keep_trajectories=False)
    return {"rows": run.rows, "wall_time_s": run.wall_time}


@dataclass
class Result:
    spec: ControllerSpec
    condition: Condition
    rows: list[dict[str, Any]]
    wall_time: float
    cached: bool


# -- entry points --------------------------------------------------------------------------------

def run_robustness(args: RobustnessArgs) -> dict[str, Any]:
    """Run every selected controller under every selected condition and write the outputs.

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    from .robustness_report import format_number, unit_stats, write_outputs

    cost = BenchmarkCost()
    cases = first_cases(args.n_random, args.seed, args.max_cases)
    conditions = [CONDITIONS[n] for n in CONDITION_NAMES if n in set(args.conditions)]
    out = Path(args.out_dir)
    t0 = time.perf_counter()

    def log(text: str) -> None:
        if args.progress:
            print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    specs = controller_specs(args)
    if any(s.family not in ("pd-1ms", "lqr") for s in specs):
        import torch

        torch.set_num_threads(args.threads)
    log(f"{len(specs)} controllers x {len(conditions)} conditions x {len(cases)} cases")
    results: list[Result] = []
    for spec in specs:
        for cond in conditions:
            key = _cache_key(spec, cond, cases, cost)
            path = _cache_path(out, spec, cond)
            entry = _load_cached(path, key) if args.resume else None
            cached = entry is not None
            if entry is None:
                entry = {"key": key, **_run_unit(spec, cond, cases, cost)}
                write_text_atomic(path, json.dumps(entry))
            results.append(Result(spec, cond, entry["rows"], float(entry["wall_time_s"]),
                                   cached))
            st = unit_stats(entry["rows"])
            log(f"{spec.name} x {cond.name}: success {st.get('success_rate', math.nan):.2f}, "
                f"mean J {format_number(st.get('J_mean'))}" + (" (cached)" if cached else ""))
    summary = write_outputs(results, cases, conditions, cost, args,
                            wall_time=time.perf_counter() - t0)
    log(f"outputs written to {out}")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym robustness`` and ``baselines/robustness.py``."""
    args = parse_dataclass(RobustnessArgs, argv, description=__doc__.splitlines()[0],
                           prog="mt-gym robustness")
    summary = run_robustness(args)
    print(json.dumps({k: summary[k] for k in ("n_cases", "n_results", "n_reused",
                                              "wall_time_s")}))
    return 0
