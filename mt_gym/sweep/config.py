"""The sweep file: what to train, how long, how to evaluate, and what to search.

A sweep file is YAML, read with ``yaml.safe_load``; every field but ``algos`` and ``seeds`` is
optional (defaults in brackets)::

    name: example                      # [the file's stem] names the Ray experiments
    results_dir: runs/sweeps/example   # [mt_gym-results/sweeps/{name}] the one results folder
    algos: [ppo, sac]                  # algorithms of mt_gym.rl (ppo, sac)
    seeds: [1, 2, 3]                   # training seeds
    envs:                              # [one variant "default" of AgonistAntagonist-v0]
      - name: default                  # folder name of the variant
        id: AgonistAntagonist-v0       # env id: the section of the zoo file
        kwargs: {}                     # merged into the zoo file's env_kwargs
        overrides: {}                  # {algo: {zoo key: value}} for this variant only
    hyperparams: {ppo: agents/hyperparams/ppo.yml}   # [agents/hyperparams/{algo}.yml]
    overrides:                         # {algo: {zoo key: value}}, for every variant;
      ppo: {n_envs: 4}                 #   a dotted key sets a nested value
    n_timesteps: 200000                # [0: the zoo file's] an int or {algo: int}
    train:                             # arguments of mt_gym.rl.training.TrainConfig
      eval_freq: 20000                 # [20000]
      checkpoint_freq: 50000           # [50000]
      n_validation: 8                  # [8]
      threads: 1                       # [1] torch threads (and CPUs) per trial
      tensorboard: true                # [true]
    evaluation:                        # the benchmark's cases (mt_gym.benchmark.cases)
      n_random: 39                     # [39]
      max_cases: 0                     # [0: all]
      analytic: true                   # [true] the PD and the LQR in the aggregated tables
      optimal_cache: ""                # [""] a cache of mt_gym.optimal adds the bound J*
    time_budget_s: 0                   # [0: none] Ray Tune's time budget of the whole sweep
    search:                            # [none] a hyperparameter search instead of a grid
      num_samples: 16                  # trials per (variant, algo)
      metric: validation_J             # [validation_J] or validation_success
      searcher: optuna                 # [optuna] or random
      scheduler: asha                  # [asha] or none (asha: early stopping)
      report_every: 20000              # [n_timesteps] env steps between reports (rungs):
                                       #   validation at least this often, and the best
                                       #   validation score so far reported at each rung
      grace_period: 1                  # [1] rungs before asha may stop a trial
      reduction_factor: 2              # [2]
      seed: 0                          # [0] seed of the searcher
      space:                           # {algo: {zoo key: distribution}}
        ppo:
          learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
          n_steps: {choice: [256, 512, 1024]}
          policy_kwargs.log_std_init: {uniform: [-2.0, 0.0]}

Relative paths are taken from the current folder and made absolute when the file is read, so
that Ray's workers, whatever their folder, find them. Every trial's zoo section is built and
validated by :func:`mt_gym.rl.hyperparams.parse_hyperparams` when the file is read: a bad
field fails before Ray starts, with a :class:`ValueError` naming it.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..benchmark.cases import BENCHMARK_SEED
from ..checks import require_bool, require_choice, require_int, require_number, require_str
from ..ids import ENV_ID
from ..outputs import RESULTS_ROOT
from ..rl.hyperparams import default_hyperparams_path, parse_hyperparams, read_yaml
from ..rl.zoo import ALGOS
from .space import check_space

__all__ = ["SweepConfig", "load_sweep", "parse_sweep"]

#: Search metrics and their direction: the validation set of the training pipeline, never
#: the held-out benchmark cases (a search that picks on them would overfit the benchmark).
SEARCH_METRICS = {"validation_J": "min", "validation_success": "max"}
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_TOP = ("name", "results_dir", "algos", "seeds", "envs", "hyperparams", "overrides",
        "n_timesteps", "train", "evaluation", "time_budget_s", "search")


@dataclass(frozen=True)
class EnvVariant:
    """One env variant: an env id (a section of the zoo file) and its ``env_kwargs``.

    Attributes
    ----------
    name : str
        Folder name of the variant in the results folder.
    env_id : str
    kwargs : dict
        Merged into the zoo file's ``env_kwargs`` (mappings merged key by key).
    overrides : dict
        ``{algo: {zoo key: value}}`` applied after the sweep-wide overrides.
    """

    name: str
    env_id: str = ENV_ID
    kwargs: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class TrainSettings:
    """Arguments of :class:`mt_gym.rl.training.TrainConfig` shared by every trial."""

    eval_freq: int = 20_000
    checkpoint_freq: int = 50_000
    n_validation: int = 8
    threads: int = 1
    tensorboard: bool = True


@dataclass(frozen=True)
class EvaluationSettings:
    """The benchmark cases every trained agent is scored on (:func:`benchmark_cases`)."""

    n_random: int = 39
    max_cases: int = 0
    seed: int = BENCHMARK_SEED
    analytic: bool = True
    optimal_cache: str = ""


@dataclass(frozen=True)
class SearchSettings:
    """A hyperparameter search (module docstring); ``space`` maps algo -> key -> entry."""

    space: dict[str, dict[str, dict[str, Any]]]
    num_samples: int = 8
    metric: str = "validation_J"
    searcher: str = "optuna"
    scheduler: str = "asha"
    report_every: int = 0
    grace_period: int = 1
    reduction_factor: int = 2
    seed: int = 0

    @property
    def mode(self) -> str:
        """``min`` or ``max``: the direction of :attr:`metric`."""
        return SEARCH_METRICS[self.metric]


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file (module docstring).

    Attributes
    ----------
    name : str
    results_dir : Path
        Absolute.
    algos : tuple of str
    seeds : tuple of int
    envs : tuple of EnvVariant
    hyperparams : dict
        algo -> absolute path of its zoo file.
    overrides : dict
        algo -> zoo key -> value (every variant).
    n_timesteps : dict
        algo -> the largest training budget of its trials [env steps] (from the zoo file
        and the overrides where the sweep file gives none).
    budgets : dict
        algo -> the sweep file's ``n_timesteps`` (0: the zoo section's, after overrides).
    train, evaluation : TrainSettings, EvaluationSettings
    time_budget_s : float
        0 for none.
    search : SearchSettings or None
        ``None`` for a grid of algos x seeds x variants.
    raw : dict
        The file as read.
    workdir : Path
        The working directory of the sweep command (where it was parsed): its records, the
        trials' included, name paths relative to it (:mod:`mt_gym.record_paths`), since the
        trials run in Ray's workers, in working directories of Ray's.
    """

    name: str
    results_dir: Path
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    envs: tuple[EnvVariant, ...]
    hyperparams: dict[str, Path]
    overrides: dict[str, dict[str, Any]]
    n_timesteps: dict[str, int]
    budgets: dict[str, int]
    train: TrainSettings
    evaluation: EvaluationSettings
    time_budget_s: float = 0.0
    search: SearchSettings | None = None
    raw: dict[str, Any] = field(default_factory=dict, repr=False)
    workdir: Path = field(default_factory=Path.cwd)

    def section(self, variant: EnvVariant, algo: str) -> dict[str, Any]:
        """The zoo section of ``algo`` on ``variant`` (file, overrides, env kwargs, budget)."""
        return zoo_section(self.hyperparams[algo], variant, algo,
                           self.overrides.get(algo, {}), self.budgets[algo])


# -- validation helpers --------------------------------------------------------------------------

def _int(name: str, value: Any, minimum: int = 0) -> int:
    # a YAML file's counts may be whole floats (the zoo's ``!!float 1e6``)
    return require_int(name, value, minimum, whole_float=True)


def _mapping(name: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be a mapping, got {value!r}")
    return dict(value)


def _known(name: str, value: dict[str, Any], keys: tuple[str, ...]) -> None:
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise ValueError(f"{name} has unknown keys {unknown}; valid: {list(keys)}")


def _algo_map(name: str, value: Any, algos: tuple[str, ...]) -> dict[str, Any]:
    """``value`` as algo -> entry, keys checked against the known algorithms (entries of
    known algorithms the sweep does not run are kept and unused)."""
    out = _mapping(name, value)
    for algo in out:
        if algo not in ALGOS:
            raise ValueError(f"{name}.{algo}: not one of the algorithms {list(ALGOS)}")
    return {a: v for a, v in out.items() if a in algos}


def _path(value: Any, name: str) -> Path:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty path, got {value!r}")
    return Path(value).expanduser().resolve()


def set_dotted(section: dict[str, Any], key: str, value: Any) -> None:
    """Set ``section[a][b] = value`` for ``key = "a.b"`` (mappings created as needed).

    Examples
    --------
    >>> s = {"policy_kwargs": {"net_arch": [64]}}
    >>> set_dotted(s, "policy_kwargs.log_std_init", -1.0)
    >>> s
    {'policy_kwargs': {'net_arch': [64], 'log_std_init': -1.0}}
    """
    parts = key.split(".")
    node = section
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if isinstance(child, str):  # the zoo's Python form, "dict(net_arch=[64], ...)"
            from ..rl.zoo_format import parse_python_kwargs

            child = node[part] = parse_python_kwargs(child, part)
        if not isinstance(child, dict):
            raise ValueError(f"{key}: {part} is not a mapping in the zoo section")
        node = child
    node[parts[-1]] = copy.deepcopy(value)


def _merge_env_kwargs(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = copy.deepcopy(value)
    return out


def zoo_section(hyperparams: Path, variant: EnvVariant, algo: str, overrides: dict[str, Any],
                n_timesteps: int) -> dict[str, Any]:
    """The zoo section one trial trains with: the ``variant.env_id`` section of the file
    ``hyperparams``, then the sweep's ``overrides``, the variant's overrides of ``algo``, the
    variant's env kwargs and the budget ``n_timesteps`` (if positive).

    Raises
    ------
    ValueError
        If the file lacks the section or the result is not a valid zoo section.
    """
    with open(hyperparams, encoding="utf-8") as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict) or not isinstance(data.get(variant.env_id), dict):
        raise ValueError(f"hyperparams.{algo}: {hyperparams} has no section {variant.env_id!r}")
    section = copy.deepcopy(data[variant.env_id])
    for key, value in {**overrides, **variant.overrides.get(algo, {})}.items():
        set_dotted(section, key, value)
    if variant.kwargs:
        section["env_kwargs"] = _merge_env_kwargs(section.get("env_kwargs") or {}, variant.kwargs)
    if n_timesteps > 0:
        section["n_timesteps"] = int(n_timesteps)
    return section


def _variants(value: Any, algos: tuple[str, ...]) -> tuple[EnvVariant, ...]:
    import gymnasium as gym

    import mt_gym  # noqa: F401  (registers the ids)

    if value is None:
        return (EnvVariant("default"),)
    if not isinstance(value, list) or not value:
        raise ValueError(f"envs must be a non-empty list of variants, got {value!r}")
    out = []
    for i, item in enumerate(value):
        where = f"envs[{i}]"
        if isinstance(item, str):
            item = {"id": item}
        item = _mapping(where, item)
        _known(where, item, ("name", "id", "kwargs", "overrides"))
        env_id = item.get("id", ENV_ID)
        if not isinstance(env_id, str) or env_id not in gym.registry:
            raise ValueError(f"{where}.id: {env_id!r} is not a registered env id")
        name = item.get("name", "default" if len(value) == 1 else f"v{i}")
        if not isinstance(name, str) or not _NAME.match(name) or "__" in name:
            raise ValueError(f"{where}.name must be a folder name of letters, digits, '.', '-' "
                             f"or '_' (no '__'), got {name!r}")
        overrides = _algo_map(f"{where}.overrides", item.get("overrides"), algos)
        for algo, ov in overrides.items():
            overrides[algo] = _mapping(f"{where}.overrides.{algo}", ov)
        out.append(EnvVariant(name, env_id, _mapping(f"{where}.kwargs", item.get("kwargs")),
                              overrides))
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise ValueError(f"envs: variant names must be unique, got {names}")
    return tuple(out)


def _unique_list(name: str, value: Any, check: Any) -> tuple[Any, ...]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{name} must be a non-empty list, got {value!r}")
    items = tuple(check(f"{name}[{i}]", v) for i, v in enumerate(value))
    if len(set(items)) != len(items):
        raise ValueError(f"{name} must not repeat entries, got {list(items)}")
    return items


def _algo(name: str, value: Any) -> str:
    return str(require_choice(name, value, ALGOS))


def _settings(cls: type, name: str, value: Any, extra: dict[str, Any] | None = None) -> Any:
    data = _mapping(name, value)
    defaults = cls()
    _known(name, data, tuple(f for f in vars(defaults)))
    out = {}
    for key, default in vars(defaults).items():
        v = data.get(key, default)
        if isinstance(default, bool):
            v = require_bool(f"{name}.{key}", v)
        elif isinstance(default, int):
            v = _int(f"{name}.{key}", v, 1 if key == "threads" else 0)
        elif isinstance(default, str):
            v = require_str(f"{name}.{key}", v)
            if key == "optimal_cache" and v:
                v = str(_path(v, f"{name}.{key}"))
        out[key] = v
    return cls(**out)


def _search(value: Any, algos: tuple[str, ...], budgets: dict[str, int]) -> SearchSettings:
    data = _mapping("search", value)
    _known("search", data, ("space", "num_samples", "metric", "searcher", "scheduler",
                            "report_every", "grace_period", "reduction_factor", "seed"))
    space = _algo_map("search.space", data.get("space"), algos)
    for algo in algos:
        if not isinstance(space.get(algo), dict) or not space[algo]:
            raise ValueError(f"search.space.{algo}: every algo of the sweep needs a search space")
        check_space(space[algo], f"search.space.{algo}")
    metric = data.get("metric", "validation_J")
    if metric not in SEARCH_METRICS:
        raise ValueError(f"search.metric must be one of {list(SEARCH_METRICS)}, got {metric!r}")
    searcher = data.get("searcher", "optuna")
    if searcher not in ("optuna", "random"):
        raise ValueError(f"search.searcher must be 'optuna' or 'random', got {searcher!r}")
    scheduler = data.get("scheduler", "asha")
    if scheduler is None:
        scheduler = "none"
    if scheduler not in ("asha", "none"):
        raise ValueError(f"search.scheduler must be 'asha' or 'none', got {scheduler!r}")
    report_every = _int("search.report_every", data.get("report_every", 0))
    if report_every and any(report_every > b for b in budgets.values()):
        raise ValueError(f"search.report_every ({report_every}) exceeds a budget {budgets}")
    reduction = _int("search.reduction_factor", data.get("reduction_factor", 2), 2)
    return SearchSettings(
        space={a: dict(space[a]) for a in algos},
        num_samples=_int("search.num_samples", data.get("num_samples", 8), 1),
        metric=metric, searcher=searcher, scheduler=scheduler, report_every=report_every,
        grace_period=_int("search.grace_period", data.get("grace_period", 1), 1),
        reduction_factor=reduction, seed=_int("search.seed", data.get("seed", 0)))


def parse_sweep(data: Any, name: str = "sweep", results_dir: str | Path | None = None,
                ) -> SweepConfig:
    """Validate a parsed sweep file (module docstring).

    Parameters
    ----------
    data : dict
        The file as ``yaml.safe_load`` returns it.
    name : str
        Default of ``name`` (the file's stem).
    results_dir : str or Path, optional
        Replaces the file's ``results_dir``.

    Raises
    ------
    ValueError
        For a missing, unknown or invalid field; the message names it.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a sweep file must be a mapping, got {type(data).__name__}")
    _known("sweep file", data, _TOP)
    name = data.get("name", name)
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name must be a folder name, got {name!r}")
    for key in ("algos", "seeds"):
        if key not in data:
            raise ValueError(f"{key} is required")
    algos = _unique_list("algos", data["algos"], _algo)
    seeds = _unique_list("seeds", data["seeds"], _int)
    envs = _variants(data.get("envs"), algos)
    hp_files = _algo_map("hyperparams", data.get("hyperparams"), algos)
    hyperparams = {a: _path(hp_files[a], f"hyperparams.{a}") if a in hp_files
                   else default_hyperparams_path(a).resolve() for a in algos}
    for algo, path in hyperparams.items():
        if not path.is_file():
            raise ValueError(f"hyperparams.{algo}: no file {path}")
    overrides = _algo_map("overrides", data.get("overrides"), algos)
    for algo, ov in overrides.items():
        overrides[algo] = _mapping(f"overrides.{algo}", ov)
    budget = data.get("n_timesteps", 0)
    if isinstance(budget, dict):
        budget = _algo_map("n_timesteps", budget, algos)
        budgets = {a: _int(f"n_timesteps.{a}", budget.get(a, 0)) for a in algos}
    else:
        budgets = {a: _int("n_timesteps", budget) for a in algos}
    train = _settings(TrainSettings, "train", data.get("train"))
    evaluation = _settings(EvaluationSettings, "evaluation", data.get("evaluation"))
    time_budget = require_number("time_budget_s", data.get("time_budget_s", 0), 0)
    # every trial's zoo section, validated now; budgets resolved from the files
    resolved: dict[str, int] = {}
    for variant in envs:
        for algo in algos:
            where = f"envs[{envs.index(variant)}] ({variant.name}), {algo}"
            try:
                section = zoo_section(hyperparams[algo], variant, algo,
                                      overrides.get(algo, {}), budgets[algo])
                hp = parse_hyperparams({variant.env_id: section}, variant.env_id, algo)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
            resolved[algo] = max(resolved.get(algo, 0), hp.n_timesteps) if not budgets[algo] \
                else budgets[algo]
    search = _search(data["search"], algos, resolved) if data.get("search") is not None else None
    if search is not None:
        for algo in algos:  # a sampled value must still make a valid section
            for key, entry in search.space[algo].items():
                kind, args = next(iter(entry.items()))
                probe = envs[0]
                section = zoo_section(hyperparams[algo], probe, algo, overrides.get(algo, {}),
                                      budgets[algo])
                try:
                    set_dotted(section, key, args[0])
                    parse_hyperparams({probe.env_id: section}, probe.env_id, algo)
                except ValueError as exc:
                    raise ValueError(f"search.space.{algo}.{key} ({kind}): {exc}") from None
    results = results_dir if results_dir else data.get("results_dir", f"{RESULTS_ROOT}/sweeps/{name}")
    return SweepConfig(
        name=name, results_dir=_path(str(results), "results_dir"), algos=algos, seeds=seeds,
        envs=envs, hyperparams=hyperparams, overrides=overrides, n_timesteps=resolved,
        budgets=budgets,
        train=train, evaluation=evaluation, time_budget_s=float(time_budget), search=search,
        raw=copy.deepcopy(data))


def load_sweep(path: str | Path, results_dir: str | Path | None = None) -> SweepConfig:
    """Read the sweep file ``path`` with ``yaml.safe_load`` and validate it (:func:`parse_sweep`).

    Raises
    ------
    ValueError
        For an invalid field (named in the message).
    """
    path = Path(path)
    data = read_yaml(path)
    try:
        return parse_sweep(data, name=path.stem, results_dir=results_dir)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None

