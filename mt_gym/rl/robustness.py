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

import csv
import dataclasses
import hashlib
import io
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

from ..cli_args import parse_dataclass
from ..controllers import SwitchedLQR, SwitchedTanhPD
from ..cost import BenchmarkCost
from ..io import replace_marked_block, write_text_atomic
from ..variants import Disturbance, Fixed, ParameterRandomization, SineReference
from . import ENV_ID
from .benchmark import agent_control_dt, find_agents, run_policy
from .cases import BENCHMARK_SEED, BenchmarkCase, first_cases
from .metrics import METRICS

__all__ = ["Condition", "CONDITIONS", "CONDITION_NAMES", "RANDOMIZED_ENV_ID", "BaseObservation",
           "base_observation", "ControllerSpec", "RobustnessArgs", "run_robustness", "main",
           "FAMILY_ORDER"]

RANDOMIZED_ENV_ID = "AgonistAntagonistRandomized-v0"
FAMILY_ORDER = ("pd-1ms", "lqr", "ppo", "ppo-rand", "sac", "sac-rand")
_LABELS = {"pd-1ms": "paper's PD, 1 ms", "lqr": "switched LQR", "ppo": "PPO",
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


def _help(text: str) -> dict[str, str]:
    return {"help": text}


@dataclass
class RobustnessArgs:
    """Arguments of the robustness benchmark (each field is a ``--flag``)."""

    agents_dir: str = field(default="agents", metadata=_help(
        "folder with {algo}/{env}_{seed}/ agents ('' for none)"))
    algos: tuple[str, ...] = field(default=("ppo", "sac"), metadata=_help("agent algorithms"))
    randomized: bool = field(default=True, metadata=_help(
        f"also the agents trained on {RANDOMIZED_ENV_ID} ({{algo}}-rand-{{seed}})"))
    controllers: tuple[str, ...] = field(default=(), metadata=_help(
        "only these controllers or families, e.g. pd-1ms lqr ppo-rand (none: all)"))
    conditions: tuple[str, ...] = field(default=CONDITION_NAMES, metadata=_help(
        "conditions to run (module docstring)"))
    out_dir: str = field(default="results/robustness", metadata=_help("output folder"))
    readme: str = field(default="README.md", metadata=_help(
        "README whose robustness block is rewritten ('' to skip)"))
    n_random: int = field(default=39, metadata=_help("random cases (besides the 21 fixed)"))
    seed: int = field(default=BENCHMARK_SEED, metadata=_help("seed of the random cases"))
    max_cases: int = field(default=0, metadata=_help("use only the first N cases (0: all)"))
    resume: bool = field(default=False, metadata=_help(
        "reuse the (controller, condition) results of {out_dir}/cache/ whose key matches"))
    progress: bool = field(default=True, metadata=_help("show progress"))
    threads: int = field(default=1, metadata=_help("torch CPU threads"))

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
class _Result:
    spec: ControllerSpec
    condition: Condition
    rows: list[dict[str, Any]]
    wall_time: float
    cached: bool


# -- statistics ----------------------------------------------------------------------------------

def _unit_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["status"] == "ok"]
    out: dict[str, Any] = {"n_cases": len(rows), "n_ok": len(ok)}
    if not ok:
        return out
    j = np.array([r["J"] for r in ok], dtype=float)
    settle = np.array([r["settling_time"] for r in ok], dtype=float)
    settle = settle[np.isfinite(settle)]
    out.update({
        "success_rate": float(np.mean([r["success"] for r in ok])),
        "J_mean": float(j.mean()), "J_median": float(np.median(j)), "J_max": float(j.max()),
        "terminated": int(sum(bool(r["terminated"]) for r in ok)),
        "ise_mean": float(np.mean([r["ise"] for r in ok])),
        "settling_time_mean": float(settle.mean()) if settle.size else math.nan,
        "settling_time_n": int(settle.size),
    })
    return out


def summarise(results: list[_Result], conditions: list[Condition]) -> dict[str, Any]:
    """Per controller and condition, per family (mean and std over seeds), and the comparison of
    the randomised agents with the nominal ones."""
    controllers: dict[str, dict[str, Any]] = {}
    for res in results:
        c = controllers.setdefault(res.spec.name, {
            "family": res.spec.family, "seed": res.spec.seed,
            "control_dt": res.spec.control_dt, "conditions": {}})
        c["conditions"][res.condition.name] = _unit_stats(res.rows)
    families: dict[str, dict[str, Any]] = {}
    for fam in FAMILY_ORDER:
        members = [n for n, c in controllers.items() if c["family"] == fam]
        if not members:
            continue
        per_cond = {}
        for cond in conditions:
            stats = [controllers[n]["conditions"].get(cond.name, {}) for n in members]
            agg: dict[str, Any] = {}
            for key in ("success_rate", "J_mean", "J_median"):
                vals = np.array([s.get(key, math.nan) for s in stats], dtype=float)
                agg[key] = float(vals.mean())
                agg[key + "_seed_std"] = float(vals.std()) if len(members) > 1 else math.nan
            agg["terminated"] = int(sum(s.get("terminated", 0) for s in stats))
            per_cond[cond.name] = agg
        families[fam] = {"label": _LABELS[fam], "n_seeds": len(members), "runs": members,
                         "conditions": per_cond}
    return {"conditions": {c.name: {"env_kwargs": c.kwargs_text(), "description": c.description}
                           for c in conditions},
            "controllers": controllers, "families": families,
            "comparison": _comparison(families, conditions)}


def _comparison(families: dict[str, Any], conditions: list[Condition]) -> dict[str, Any]:
    """Mean over the non-nominal conditions of each family's success rate and mean J."""
    others = [c.name for c in conditions if c.name != "nominal"]
    out: dict[str, Any] = {"conditions": others, "families": {}}
    if not others:
        return out
    for fam, f in families.items():
        out["families"][fam] = {
            "success_rate": float(np.mean([f["conditions"][c]["success_rate"] for c in others])),
            "J_mean": float(np.mean([f["conditions"][c]["J_mean"] for c in others])),
        }
    return out


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


def _comparison_sentence(summary: dict[str, Any], agents_dir: str) -> str:
    comp = summary["comparison"]
    fams = comp["families"]
    n = len(comp["conditions"])
    if not n:
        return "No non-nominal condition was run: nothing to compare."
    parts = []
    for algo in ("ppo", "sac"):
        nom, rand = fams.get(algo), fams.get(f"{algo}-rand")
        if nom is None and rand is None:
            continue

        def text(f: dict[str, Any] | None) -> str:
            return "not found" if f is None else \
                f"{f['success_rate']:.2f} (mean J {_fmt(f['J_mean'])} s)"

        parts.append(f"{algo} {text(nom)} vs {algo}-rand {text(rand)}")
    if not parts:
        where = f"in `{agents_dir}`" if agents_dir else "(no agents folder given)"
        return f"No trained agents {where}: nothing to compare."
    return (f"Mean success over the {n} non-nominal conditions (mean over seeds, then over "
            f"conditions): " + "; ".join(parts) + "." + _mismatch_sentence(summary))


#: Nominal success from which a seed counts as having learned the task.
LEARNED_NOMINAL = 0.9


def _mismatch_sentence(summary: dict[str, Any]) -> str:
    """Success over the plant mismatches of the seeds that learned the nominal task: what
    training on the randomised plant is for, without the seeds that failed to train."""
    mismatch = [c for c in MISMATCH_CONDITIONS if c in summary["conditions"]]
    if not mismatch or "nominal" not in summary["conditions"]:
        return ""
    parts = []
    for fam in FAMILY_ORDER:
        if fam in ("pd-1ms", "lqr"):
            continue
        runs = [c for c in summary["controllers"].values() if c["family"] == fam]
        learned = [c for c in runs
                   if c["conditions"]["nominal"].get("success_rate", 0.0) >= LEARNED_NOMINAL]
        if runs:
            rates = [np.mean([c["conditions"][m]["success_rate"] for m in mismatch])
                     for c in learned]
            rate = f"{100 * np.mean(rates):.0f} %" if rates else "–"
            parts.append(f"{fam} {rate} ({len(learned)} of {len(runs)} seeds)")
    if not parts:
        return ""
    return (f" Over the plant mismatches ({', '.join(f'`{m}`' for m in mismatch)}), counting "
            f"only the seeds with at least {100 * LEARNED_NOMINAL:.0f} % nominal success: "
            + "; ".join(parts) + ".")


def _notes(summary: dict[str, Any]) -> list[str]:
    """Generated remarks: conditions under which no controller succeeds, and controllers that
    fail the nominal task."""
    out = []
    ctrl = summary["controllers"]
    for cond in summary["conditions"]:
        rates = [c["conditions"][cond].get("success_rate", math.nan) for c in ctrl.values()
                 if cond in c["conditions"]]
        if rates and all(r == 0 for r in rates):
            out.append(f"No controller succeeds under `{cond}` (every episode ends outside the "
                       "1 mm band): compare J there.")
    if "nominal" in summary["conditions"]:
        weak = [n for n, c in ctrl.items()
                if c["conditions"].get("nominal", {}).get("success_rate", 1.0) < 0.5]
        if weak:
            out.append("Below 50 % success on the nominal task already: "
                       + ", ".join(f"`{n}`" for n in weak) + ".")
    return out


# -- outputs -------------------------------------------------------------------------------------

def _csv_text(results: list[_Result], cases: list[BenchmarkCase]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    state_cols = ["x1_0", "x2_0", "F1_0", "F2_0", "a1_0", "a2_0"]
    writer.writerow(["controller", "family", "seed", "condition", "case", "episode_seed",
                     *state_cols, "control_dt", "status", "terminated", *METRICS])
    index = {c.name: k for k, c in enumerate(cases)}
    for res in results:
        s = res.spec
        for row in res.rows:
            k = index[row["case"]]
            writer.writerow([s.name, s.family, "" if s.seed is None else s.seed,
                             res.condition.name, row["case"], k,
                             *(repr(float(v)) for v in cases[k].state),
                             repr(float(row["control_dt"])), row["status"],
                             "" if row["terminated"] is None else int(row["terminated"]),
                             *(repr(float(row[m])) for m in METRICS)])
    return buf.getvalue()


def _cell(stats: dict[str, Any]) -> str:
    if "success_rate" not in stats or math.isnan(stats["success_rate"]):
        return "–"
    return f"{100 * stats['success_rate']:.0f} % · {_fmt(stats['J_mean'])}"


def family_table(summary: dict[str, Any]) -> str:
    """Markdown: one row per family, ``success % · mean J [s]`` per condition."""
    names = list(summary["conditions"])
    lines = ["| controller | seeds | " + " | ".join(f"`{c}`" for c in names) + " |",
             "|---|---|" + "---|" * len(names)]
    for fam in summary["families"].values():
        cells = [_cell(fam["conditions"][c]) for c in names]
        lines.append(f"| {fam['label']} | {fam['n_seeds']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def controller_table(summary: dict[str, Any]) -> str:
    """Markdown: one row per controller (each seed), ``success % · mean J [s]`` per condition."""
    names = list(summary["conditions"])
    lines = ["| controller | dt [ms] | " + " | ".join(f"`{c}`" for c in names) + " |",
             "|---|---|" + "---|" * len(names)]
    for name, c in summary["controllers"].items():
        cells = [_cell(c["conditions"].get(k, {})) for k in names]
        lines.append(f"| {name} | {1e3 * c['control_dt']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def condition_table(summary: dict[str, Any]) -> str:
    lines = ["| condition | env kwargs | what changes |", "|---|---|---|"]
    for name, c in summary["conditions"].items():
        lines.append(f"| `{name}` | `{c['env_kwargs']}` | {c['description']} |")
    return "\n".join(lines)


def _intro(n_cases: int, cost: BenchmarkCost) -> str:
    return (f"The benchmark's controllers on its first {n_cases} held-out cases under plant "
            "mismatch, sensor noise and delay, a push and a moving target (`mt_gym.rl.robustness`"
            "; each condition is a set of `AgonistAntagonist-v0` kwargs). Each controller at its "
            f"own control period over T = {cost.horizon:g} s, case k's reset seeded with k; cells: "
            "success rate (not terminated and |x̃1| < 1 mm over the last 0.5 s) · mean "
            "`BenchmarkCost` J [s] over the cases; for several seeds the mean over seeds. "
            "`-rand`: agents trained on `AgonistAntagonistRandomized-v0` (mass, Fv, F0M, τ and "
            "LsT drawn per episode). Generated by `mt-gym robustness`.")


def _bullets(summary: dict[str, Any]) -> list[str]:
    notes = _notes(summary)
    return ["", *(f"* {n}" for n in notes)] if notes else []


def _markdown(summary: dict[str, Any], n_cases: int, cost: BenchmarkCost, agents_dir: str,
              image: str | None) -> str:
    lines = ["## Robustness", "", _intro(n_cases, cost), "", "### Conditions", "",
             condition_table(summary), "", "### Per family", "", family_table(summary), "",
             _comparison_sentence(summary, agents_dir), *_bullets(summary), "",
             "### Per controller", "",
             controller_table(summary)]
    if image:
        lines += ["", f"![robustness]({image})"]
    return "\n".join(lines) + "\n"


def _plot(path: Path, summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from .report import _savefig

    rows = list(summary["controllers"])
    cols = list(summary["conditions"])
    succ = np.full((len(rows), len(cols)), np.nan)
    jm = np.full_like(succ, np.nan)
    for i, name in enumerate(rows):
        for j, cond in enumerate(cols):
            st = summary["controllers"][name]["conditions"].get(cond, {})
            succ[i, j] = 100 * st.get("success_rate", np.nan)
            jm[i, j] = st.get("J_mean", np.nan)
    width = max(8.0, 1.9 + 0.85 * len(cols))
    height = 1.2 + 0.42 * len(rows)
    fig, axes = plt.subplots(1, 2, figsize=(2 * width * 0.6, height), constrained_layout=True)
    finite = jm[np.isfinite(jm) & (jm > 0)]
    lo, hi = (finite.min(), finite.max()) if finite.size else (1e-3, 1.0)
    if hi <= lo:
        hi = lo * 10
    panels = ((axes[0], succ, "success rate [%]", plt.get_cmap("RdYlGn"), None),
              (axes[1], jm, "mean J [s] (log colour)", plt.get_cmap("viridis_r"),
               LogNorm(lo, hi)))
    for ax, data, title, cmap, norm in panels:
        if norm is None:
            im = ax.imshow(data, cmap=cmap, vmin=0.0, vmax=100.0, aspect="auto")
        else:
            im = ax.imshow(np.where(data > 0, data, np.nan), cmap=cmap, norm=norm, aspect="auto")
        ax.set_xticks(range(len(cols)), cols, rotation=40, ha="right", fontsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.8)
        for i in range(len(rows)):
            for j in range(len(cols)):
                v = data[i, j]
                if not np.isfinite(v):
                    text = "–"
                elif norm is None:
                    text = f"{v:.0f}"
                else:
                    text = _fmt(float(v), 2)
                level = 0.5 if not np.isfinite(v) else (v / 100 if norm is None else norm(v))
                rgba = cmap(level)
                dark = 0.299 * rgba[0] + 0.587 * rgba[1] + 0.114 * rgba[2] < 0.5
                ax.text(j, i, text, ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    fig.suptitle("Robustness: controllers x conditions (success in %, and mean J)", fontsize=11)
    _savefig(fig, path)
    plt.close(fig)


def randomized_agents_table(summary: dict[str, Any], agents_dir: str) -> str:
    """The agents trained on the randomised plant: their budgets (``config.yml``) and results
    here, as the ``randomized-agents`` block of ``agents/README.md``."""
    import yaml

    mismatch = [c for c in MISMATCH_CONDITIONS if c in summary["conditions"]]
    lines = ["| agent | env steps | wall time [s] | best validation, nominal plant (step, "
             "success, mean J) | success, nominal | mean success, plant mismatches | "
             "mean J [s], plant mismatches |", "|---|---|---|---|---|---|---|"]
    commands = []
    for name, c in summary["controllers"].items():
        if not c["family"].endswith("-rand"):
            continue
        algo = c["family"].removesuffix("-rand")
        folder = Path(agents_dir, algo, f"{RANDOMIZED_ENV_ID}_{c['seed']}")
        cfg = yaml.safe_load((folder / RANDOMIZED_ENV_ID / "config.yml").read_text(
            encoding="utf-8"))
        best = cfg.get("best") or {}
        conds = c["conditions"]
        nominal = conds.get("nominal", {}).get("success_rate", math.nan)
        succ = [conds[m].get("success_rate", math.nan) for m in mismatch if m in conds]
        cost = [conds[m].get("J_mean", math.nan) for m in mismatch if m in conds]
        lines.append(
            f"| `{algo}/{folder.name}` | {cfg.get('trained_timesteps', '?')} | "
            f"{cfg.get('wall_time_s', '?')} | {best.get('timesteps', '?')}, "
            f"{100 * best.get('success_rate', math.nan):.0f} %, {_fmt(best.get('mean_J'))} | "
            f"{100 * nominal:.0f} % | {100 * np.mean(succ) if succ else math.nan:.0f} % | "
            f"{_fmt(float(np.mean(cost))) if cost else '–'} |")
        commands.append(f"* `{name}`: `{cfg.get('command', '?')}`")
    if not commands:
        return "No agent trained on the randomised plant was found.\n"
    return "\n".join(lines + ["", f"Plant mismatches: {', '.join(mismatch)}.", ""] + commands) \
        + "\n"


def write_outputs(results: list[_Result], cases: list[BenchmarkCase], conditions: list[Condition],
                  cost: BenchmarkCost, args: RobustnessArgs, wall_time: float) -> dict[str, Any]:
    """Write every output of the module docstring and return the summary."""
    from .report import _json_safe, _relative

    out = Path(args.out_dir)
    summary = summarise(results, conditions)
    reused = sum(r.cached for r in results)
    summary.update({"n_cases": len(cases), "cases": [c.name for c in cases],
                    "wall_time_s": round(wall_time, 1), "n_results": len(results),
                    "n_reused": reused,
                    "compute_time_s": round(sum(r.wall_time for r in results), 1)})
    write_text_atomic(out / "robustness.csv", _csv_text(results, cases))
    png = out / "robustness.png"
    _plot(png, summary)
    write_text_atomic(out / "robustness.md", _markdown(summary, len(cases), cost,
                                                       args.agents_dir, png.name))
    write_text_atomic(out / "summary.json", json.dumps(_json_safe(summary), indent=1))
    if args.readme:
        readme = Path(args.readme)
        md = _relative(out / "robustness.md", readme.parent)
        reuse = f", {reused} of {len(results)} results reused from the cache" if reused else ""
        block = "\n".join([
            "## Robustness: mismatch, noise, delay, a push, tracking", "",
            _intro(len(cases), cost), "", family_table(summary), "",
            _comparison_sentence(summary, args.agents_dir), *_bullets(summary), "",
            f"![robustness]({_relative(png, readme.parent)})", "",
            f"Conditions, per-seed table: [{md}]({md}). Reproduce: `mt-gym robustness` (this "
            f"run took {wall_time:.0f} s{reuse}; the rollouts {summary['compute_time_s']:.0f} s "
            "in all; `--resume` reuses finished results)."])
        replace_marked_block(readme, "robustness", block)
    agents_readme = Path(args.agents_dir, "README.md") if args.agents_dir else None
    if agents_readme is not None and agents_readme.is_file() and not args.max_cases \
            and "<!-- randomized-agents:start -->" in agents_readme.read_text(encoding="utf-8"):
        replace_marked_block(agents_readme, "randomized-agents",
                             randomized_agents_table(summary, args.agents_dir))
    return summary


# -- entry points --------------------------------------------------------------------------------

def run_robustness(args: RobustnessArgs) -> dict[str, Any]:
    """Run every selected controller under every selected condition and write the outputs.

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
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
    results: list[_Result] = []
    for spec in specs:
        for cond in conditions:
            key = _cache_key(spec, cond, cases, cost)
            path = _cache_path(out, spec, cond)
            entry = _load_cached(path, key) if args.resume else None
            cached = entry is not None
            if entry is None:
                entry = {"key": key, **_run_unit(spec, cond, cases, cost)}
                write_text_atomic(path, json.dumps(entry))
            results.append(_Result(spec, cond, entry["rows"], float(entry["wall_time_s"]),
                                   cached))
            st = _unit_stats(entry["rows"])
            log(f"{spec.name} x {cond.name}: success {st.get('success_rate', math.nan):.2f}, "
                f"mean J {_fmt(st.get('J_mean'))}" + (" (cached)" if cached else ""))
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
