"""``mt-gym train``: train PPO or SAC on ``AgonistAntagonist-v0`` and export the agent.

A run lives in ``{runs_dir}/{env}__{algo}__{seed}__{n}/`` (``n``: the start in nanoseconds, the
folder created exclusively, so two runs never share one): TensorBoard logs (``tb/``),
``evaluations.npz`` (validation curve), ``best_model.zip``, ``checkpoint/`` (what ``--resume``
continues from), ``final_model.zip`` and ``config.yml`` (the record; its paths, as those of the
exported agent's records, relative to the working directory: :mod:`mt_gym.record_paths`). At
the end the policy that did best on the validation set
(:func:`mt_gym.benchmark.cases.validation_states`: highest success rate, then lowest mean
benchmark cost), or with ``--export final`` the final one, is exported in the zoo layout to
``{out_dir}/{algo}/{env}_{seed}/`` (see :mod:`mt_gym.rl.loading`): written into a temporary
folder and renamed into place, so it is complete or absent, all its files from one step; an
existing agent folder is replaced only with ``--overwrite``. By default runs and agents go under
``mt_gym-results/`` in the current folder, never into the shipped ``agents/``.

Validations come every ``--eval-freq`` env steps and once more after the last update: a
validation inside the last rollout (PPO) or step (SAC) sees the policy before that rollout's
update, so the curve can end with two entries at the same step, the second the final policy's.

Resume (``--resume``) continues a run only with the run's own algorithm, env, seed,
hyperparameters (the budget may grow) and normalisation, and refuses otherwise, naming the
difference; a finished run is reported as such and left unchanged. It continues from the run's
last checkpoint (:mod:`mt_gym.rl.checkpoint`: weights, optimizers, generators, envs, buffers),
so a run killed and resumed ends with the weights of the run left uninterrupted, bit for bit.

Seeds: ``random``, ``numpy`` and ``torch`` (SB3's ``set_random_seed``), the algorithm, and the
training envs (``seed + i`` for env ``i``). Torch runs on the CPU with ``threads`` threads.

Run ``mt-gym train --help`` for the flags.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import platform
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..benchmark.cases import validation_states
from ..checks import require_non_negative_int, require_positive_int
from ..cost import BenchmarkCost
from ..ids import ENV_ID
from ..outputs import RESULTS_ROOT, OutputOptions, make_unique_dir, replace_folder, write_text_atomic
from .env_factory import check_validation_plants
from .hyperparams import ACTIVATIONS, ZooHyperparams, default_hyperparams_path, load_hyperparams
from .zoo import (
    ALGOS,
    agent_dir,
    agent_files,
    relative_record,
    run_dirs,
    run_files,
    write_zoo_files,
)

__all__ = ["TrainConfig", "train"]

#: The choices of ``--export``.
EXPORTS = ("best", "final")


@dataclass
class TrainConfig(OutputOptions):
    """Settings of a training run, :func:`train` (the flags of ``mt-gym train``)."""

    algo: str = "ppo"
    """algorithm: ppo or sac"""
    seed: int = 1
    """seed of numpy, torch, the algorithm, the envs"""
    n_timesteps: int = 0
    """training budget [env steps]; 0 takes n_timesteps of the hyperparameter file"""
    env_id: str = ENV_ID
    """env id (key of the hyperparameter file)"""
    hyperparams: str = ""
    """zoo hyperparameter file; '' is agents/hyperparams/{algo}.yml"""
    runs_dir: str = f"{RESULTS_ROOT}/runs"
    """folder of the run folders"""
    out_dir: str = f"{RESULTS_ROOT}/agents"
    """the agent is exported to {out_dir}/{algo}/{env_id}_{seed}/; '' skips the export"""
    overwrite: bool = False
    """replace an existing agent folder {out_dir}/{algo}/{env_id}_{seed}/"""
    eval_freq: int = 20_000
    """env steps between validations (0: only at the end)"""
    export: str = "best"
    """the policy exported: 'best' on validation, or 'final' (the validations then only record
    the curve; training does not depend on them)"""
    n_validation: int = 8
    """random states of the validation set (besides 4 rest starts)"""
    validate_on: str = "nominal"
    """validation plant: 'nominal', or 'training': each validation episode draws its plant as
    a training episode does (from the validation seed), and the set adds 6 far rest starts
    (mt_gym.benchmark.cases.validation_states, far)"""
    checkpoint_freq: int = 50_000
    """env steps between checkpoints, each taken at the next rollout boundary (0: only at the end)"""
    resume: str = ""
    """run folder to continue, or 'latest' for the newest run of this env, algo and seed"""
    progress: bool = True
    """show a progress bar"""
    tensorboard: bool = True
    """write TensorBoard logs"""
    threads: int = 1
    """torch CPU threads"""
    verbose: int = 0
    """SB3 verbosity (0, 1, 2)"""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        for name in ("n_timesteps", "eval_freq", "checkpoint_freq", "n_validation", "seed"):
            require_non_negative_int(name, getattr(self, name))
        require_positive_int("threads", self.threads)
        check_validation_plants(self.validate_on)
        if self.export not in EXPORTS:
            raise ValueError(f"export must be one of {EXPORTS}, got {self.export!r}")


def versions() -> dict[str, str]:
    """Versions of Python and the libraries a run depends on."""
    import gymnasium
    import stable_baselines3
    import torch

    import mt_gym

    return {"python": platform.python_version(), "mt_gym": mt_gym.__version__,
            "stable_baselines3": str(stable_baselines3.__version__), "torch": str(torch.__version__),
            "gymnasium": str(gymnasium.__version__), "numpy": str(np.__version__),
            "platform": platform.platform()}


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def _constructor_kwargs(hp: ZooHyperparams) -> dict[str, Any]:
    """The algorithm's constructor arguments: schedules and activation names resolved, every
    key checked against the constructor's signature."""
    import torch.nn as nn

    cls = _algo_class(hp.algo)
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}
    kwargs = dict(hp.algo_kwargs)
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise ValueError(f"{hp.algo} hyperparameters: unknown keys {unknown}")
    lr = kwargs.get("learning_rate")
    if isinstance(lr, str):
        initial = float(lr[4:])
        kwargs["learning_rate"] = lambda progress_remaining: progress_remaining * initial
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    pk = dict(hp.policy_kwargs)
    if "activation_fn" in pk:
        name = str(pk["activation_fn"]).removeprefix("nn.")
        name = ACTIVATIONS.get(name.lower(), name)
        pk["activation_fn"] = getattr(nn, name)
    kwargs["policy_kwargs"] = pk
    return kwargs


def _find_latest(runs_dir: Path, env_id: str, algo: str, seed: int) -> Path:
    runs = run_dirs(runs_dir, env_id, algo, seed)
    if not runs:
        raise ValueError(f"resume='latest': no run of {env_id}/{algo}/seed {seed} in {runs_dir}")
    return runs[-1]


def _exports_best(run_dir: Path, export: str) -> bool:
    """Whether the export is the best model: asked for, and from one step (otherwise the
    final one)."""
    return export == "best" and _best_is_one_step(run_dir)


def _export(run_dir: Path, save_dir: Path, env_id: str, record: dict[str, Any],
            overwrite: bool = False, export: str = "best", best: bool | None = None) -> Path:
    """Copy the best policy (``export="final"``: the final one), its statistics (``.pkl`` and
    ``.npz``) and validation curve to the zoo layout and write the zoo's files and the record
    (:mod:`mt_gym.rl.zoo`), into a fresh folder renamed onto ``save_dir``
    (:func:`mt_gym.outputs.replace_folder`): the model and its statistics are always the same
    step's, never a stale file left beside. ``best``: :func:`_exports_best` where the caller
    has it already (the record states it), so the checkpoints are digested once."""
    run = run_files(run_dir)
    best = _exports_best(run_dir, export) if best is None else best
    if export == "best" and run["best_model"].exists() and not best:
        print(f"{run_dir}: the best model and its statistics are not from one step (the run "
              "was interrupted between them); exporting the final ones", file=sys.stderr)

    def fill(folder: Path) -> None:
        files = agent_files(folder, env_id)
        files["config"].parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run["best_model"] if best else run["final_model"], files["model"])
        vn = run["best_vecnormalize"] if best else run["final_vecnormalize"]
        for src, dst in ((vn, files["vecnormalize"]),
                         (vn.with_suffix(".npz"), files["vecnormalize_npz"])):
            if src.exists():
                shutil.copyfile(src, dst)
        write_zoo_files(folder, env_id, record)
        if run["evaluations"].exists():
            shutil.copyfile(run["evaluations"], files["evaluations"])

    return replace_folder(save_dir, fill, overwrite=overwrite)


def _best_is_one_step(run_dir: Path) -> bool:
    """Whether the run has a best model whose statistics are the same step's: ``best.json``,
    written after the pair, records their digests (one without digests, written before they
    were recorded, is trusted; a best model without ``best.json`` is not)."""
    from .callbacks import best_digests

    run = run_files(run_dir)
    if not (run["best_model"].exists() and run["best"].is_file()):
        return False
    recorded = json.loads(run["best"].read_text(encoding="utf-8")).get("sha256")
    return recorded is None or recorded == best_digests(run)


def _validation_set(n_validation: int, validate_on: str) -> np.ndarray:
    """The validation states of a run: with ``validate_on="training"`` the far rest starts
    as well (:func:`mt_gym.benchmark.cases.validation_states`)."""
    return validation_states(n_validation, far=validate_on == "training")


#: What a resume must share with the run it continues (the budget may differ).
_RESUME_FIELDS = ("algo", "env_id", "seed")


def _resume_mismatch(stored: dict[str, Any], args: TrainConfig,
                     hp: ZooHyperparams | None) -> str:
    """'' when a resume with ``args`` (and, once read, the hyperparameters ``hp``) continues
    the run whose ``config.yml`` is ``stored``, else the differences, named."""
    diffs = [f"{k}: the run has {stored.get(k)!r}, this command {getattr(args, k)!r}"
             for k in _RESUME_FIELDS if stored.get(k) != getattr(args, k)]
    if diffs or hp is None:  # another algorithm or env: other hyperparameters for that alone
        return "; ".join(diffs)
    n_validation = args.n_validation
    old = {k: v for k, v in (stored.get("hyperparams") or {}).items() if k != "n_timesteps"}
    new = {k: v for k, v in hp.raw.items() if k != "n_timesteps"}
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            what = "normalisation (normalize)" if key == "normalize" else f"hyperparameter {key}"
            diffs.append(f"{what}: the run has {old.get(key)!r}, this command {new.get(key)!r}")
    on_old = (stored.get("args") or {}).get("validate_on", "nominal")
    if on_old != args.validate_on:
        diffs.append(f"validate_on: the run has {on_old!r}, this command {args.validate_on!r}")
    n_old = len(stored.get("validation_states") or []) - len(_validation_set(0, on_old))
    if stored.get("validation_states") is not None and n_old != n_validation:
        diffs.append(f"n_validation: the run has {n_old}, this command {n_validation}")
    return "; ".join(diffs)


def _check_resume(resume_dir: Path, args: TrainConfig, hp: ZooHyperparams | None) -> dict[str, Any]:
    """Refuse a resume that would not continue ``resume_dir`` (``ValueError`` naming the
    difference; ``hp`` None checks the arguments only); return the run's ``config.yml``."""
    cfg_path = run_files(resume_dir)["config"]
    if not cfg_path.is_file():
        raise ValueError(f"resume: {resume_dir} is not a run folder (no {cfg_path.name})")
    stored = yaml.safe_load(cfg_path.read_text(encoding="utf-8")) or {}
    mismatch = _resume_mismatch(stored, args, hp)
    if mismatch:
        raise ValueError(f"resume: {resume_dir} cannot be continued with other settings "
                         f"({mismatch}); resume with the run's settings or start a new run")
    return stored


def train(args: TrainConfig, command: str = "", root: str | Path | None = None) -> Path:
    """Run (or resume) one training run; return its run folder.

    ``command`` is recorded in ``config.yml`` (the command line that started the run). The
    record names its paths relative to ``root``, the working directory of the command
    (default: the current one; :mod:`mt_gym.record_paths`), so it can be committed.

    Raises
    ------
    ValueError
        For invalid arguments or hyperparameters (the message names the field).
    """
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from .callbacks import (
        CheckpointCallback,
        ValidationCallback,
        save_model_atomic,
        save_vecnormalize_atomic,
    )
    from .checkpoint import read_progress, restore_checkpoint
    from .env_factory import make_training_vec_env

    torch.set_num_threads(args.threads)
    runs_dir = Path(args.runs_dir)
    resume_dir: Path | None = None
    if args.resume:
        resume_dir = (_find_latest(runs_dir, args.env_id, args.algo, args.seed)
                      if args.resume == "latest" else Path(args.resume))
        _check_resume(resume_dir, args, None)  # before reading another algorithm's file
    hp_path = Path(args.hyperparams) if args.hyperparams else default_hyperparams_path(args.algo)
    hp = load_hyperparams(hp_path, args.env_id, args.algo)
    total = args.n_timesteps or hp.n_timesteps
    target = agent_dir(args.out_dir, args.algo, args.env_id, args.seed) if args.out_dir else None
    progress: dict[str, Any] = {}  # the checkpoint's, read when resuming
    if resume_dir is not None:
        stored = _check_resume(resume_dir, args, hp)
        trained = stored.get("trained_timesteps")
        if trained is not None and int(trained) >= total:
            print(f"{resume_dir} has already trained its {total} steps: nothing to do",
                  file=sys.stderr)
            if target is not None and not target.exists():
                _export(resume_dir, target, args.env_id, relative_record(stored, root),
                        export=(stored.get("args") or {}).get("export", "best"))
            return resume_dir
        progress = read_progress(resume_dir)  # before any work: complete and one step's
    if target is not None and target.exists() and not args.overwrite:
        raise ValueError(f"the agent folder {target} exists; pass --overwrite to replace it, "
                         "or another --out-dir")
    run_dir = resume_dir or make_unique_dir(runs_dir, f"{args.env_id}__{args.algo}__{args.seed}")

    set_random_seed(args.seed)
    venv = make_training_vec_env(hp, args.seed, monitor_dir=None)
    cls = _algo_class(args.algo)
    cost = BenchmarkCost()
    validation = ValidationCallback(
        run_dir, _validation_set(args.n_validation, args.validate_on), hp.env_kwargs,
        args.eval_freq or total + 1, cost, verbose=args.verbose, env_wrapper=hp.env_wrapper,
        env_id=args.env_id, plants=args.validate_on)
    done = 0
    wall_before = 0.0
    model = cls(hp.policy, venv, seed=args.seed, device="cpu", verbose=args.verbose,
                **_constructor_kwargs(hp))
    if resume_dir is not None:  # the checkpoint's weights, buffers, envs and generators
        restore_checkpoint(resume_dir, model, progress)
        validation.load_state_dict(progress["validation"])
        done = int(progress["num_timesteps"])
        wall_before = float(progress.get("wall_time", 0.0))
    if args.tensorboard:
        model.set_logger(configure(str(run_files(run_dir)["tb"]), ["tensorboard"]
                                   + (["stdout"] if args.verbose else [])))
    else:
        model.set_logger(configure(None, ["stdout"] if args.verbose else []))
    checkpoint = CheckpointCallback(run_dir, args.checkpoint_freq or total + 1, validation)
    for callback in (validation, checkpoint):  # also used below when learn() has nothing to do
        callback.init_callback(model)
    checkpoint._last = done
    checkpoint.wall_offset = wall_before

    config = relative_record({
        "algo": args.algo, "env_id": args.env_id, "seed": args.seed,
        "n_timesteps": total, "hyperparams_file": str(hp_path),
        "hyperparams": hp.raw, "args": dataclasses.asdict(args),
        "command": command,
        "run_dir": str(run_dir), "versions": versions(),
        "validation_states": validation.states.tolist(),
        "resumed_from_timesteps": done if resume_dir is not None else None,
    }, root)
    write_text_atomic(run_files(run_dir)["config"], yaml.safe_dump(config, sort_keys=False))
    start = time.time()
    remaining = max(total - done, 0)
    if remaining > 0:
        model.learn(remaining, callback=[validation, checkpoint], progress_bar=args.progress,
                    reset_num_timesteps=resume_dir is None, tb_log_name="run")
    wall = wall_before + time.time() - start
    validation.num_timesteps = model.num_timesteps
    if not validation.validated_final():
        validation.evaluate()
    checkpoint.num_timesteps = model.num_timesteps
    checkpoint.save()
    run = run_files(run_dir)
    save_model_atomic(model, run["final_model"])
    save_vecnormalize_atomic(model.get_vec_normalize_env(), run["final_vecnormalize"])
    best = json.loads(run["best"].read_text()) if run["best"].exists() else None
    h = validation.history
    final = {"timesteps": int(h["timesteps"][-1]),
             "success_rate": float(np.mean(h["successes"][-1])),
             "mean_J": float(np.mean(h["costs"][-1]))}
    exports_best = _exports_best(run_dir, args.export)
    config.update({"trained_timesteps": int(model.num_timesteps), "wall_time_s": round(wall, 1),
                   "exported": "best on validation" if exports_best else "final",
                   "best": best,
                   "exported_validation": {k: v for k, v in best.items() if k != "sha256"}
                   if exports_best and best else final,
                   "steps_per_s": round(model.num_timesteps / wall, 1) if wall > 0 else None})
    write_text_atomic(run_files(run_dir)["config"], yaml.safe_dump(config, sort_keys=False))
    if target is not None:
        _export(run_dir, target, args.env_id, config, overwrite=args.overwrite, export=args.export,
                best=exports_best)
    venv.close()
    return run_dir
