"""The folder layout of runs and agents (rl-baselines3-zoo's), written down once.

Agent folder, rl-baselines3-zoo's own layout (``rl_zoo3.enjoy -f {root} --exp-id {seed}``
plays it, and the zoo's hub tooling can publish it) plus mt_gym's files::

    {root}/{algo}/{env_id}_{seed}/
        {env_id}.zip                 SB3 model (its action space is the policy's, [-1, 1]^k)
        {env_id}/config.yml          the zoo's: the hyperparameters (env_wrapper, normalize,
                                     env_kwargs, policy_kwargs in its string form), sorted
        {env_id}/args.yml            the zoo's: the arguments of its train.py
        {env_id}/command.txt         the zoo's: the command that trained the agent
        {env_id}/vecnormalize.pkl    the zoo's: observation statistics (a pickle; if normalised)
        {env_id}/vecnormalize.npz    mt_gym's: the same statistics as plain arrays
        {env_id}/mt_gym.yml          mt_gym's training record: algorithm, seed, hyperparameters,
                                     command, versions, wall time, validation states, best step
        evaluations.npz              validation curve during training

mt_gym's loader (:func:`mt_gym.rl.loading.load_agent`) reads ``mt_gym.yml``, the zip (without
unpickling) and ``vecnormalize.npz``; the zoo reads ``config.yml``, ``args.yml``, the zip and
``vecnormalize.pkl``. :func:`write_zoo_files` writes the zoo's files from the record, and
:func:`convert_agent_folder` brings a folder of the older layout (the record in ``config.yml``,
no ``.npz``) to this one: ``python baselines/zoo_export.py agents``.

Run folder (``mt-gym train``, :func:`run_files`)::

    {runs_dir}/{env_id}__{algo}__{seed}__{start [ns]}/   created exclusively (files.make_unique_dir)
        config.yml                          the run's arguments, budget and result
        evaluations.npz                     validation curve
        best_model.zip, best_vecnormalize.pkl/.npz, best.json    best on validation so far
        final_model.zip, final_vecnormalize.pkl/.npz             at the end of the budget
        checkpoint/model_{t}.zip, state_{t}.npz, replay_buffer_{t}.npz, progress.json
                                            what --resume continues from (mt_gym.rl.checkpoint)
        tb/                                 TensorBoard logs

Reading an agent's record needs only PyYAML (``yaml.safe_load``), no torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..record_paths import shipped_agents_dir

__all__ = ["AgentInfo", "agent_dir", "agent_files", "find_agent_dirs", "read_agent_info",
           "run_files", "checkpoint_files", "shipped_agents_dir", "convert_agent_folder",
           "zoo_hyperparams", "relativise_agent_folder", "ALGOS", "explicit_action_wrapper",
           "read_record", "resolve_agents_dir", "run_dirs"]

#: The algorithms of the shipped agents and of ``mt-gym train``.
ALGOS = ("ppo", "sac")


def resolve_agents_dir(agents_dir: str) -> str:
    """``agents_dir``, or :func:`shipped_agents_dir` for
    :data:`~mt_gym.benchmark.learned.SHIPPED_AGENTS` (the commands' default)."""
    from ..benchmark.learned import SHIPPED_AGENTS

    return str(shipped_agents_dir()) if agents_dir == SHIPPED_AGENTS else agents_dir


def agent_dir(root: str | Path, algo: str, env_id: str, seed: int) -> Path:
    """``{root}/{algo}/{env_id}_{seed}``: where an agent is exported and looked up."""
    return Path(root, algo, f"{env_id}_{seed}")


def agent_files(folder: str | Path, env_id: str) -> dict[str, Path]:
    """Paths of the files of an agent folder (module docstring); they need not exist."""
    folder = Path(folder)
    stats = folder / env_id
    return {
        "model": folder / f"{env_id}.zip",
        "config": stats / "config.yml",
        "args": stats / "args.yml",
        "command": stats / "command.txt",
        "vecnormalize": stats / "vecnormalize.pkl",
        "vecnormalize_npz": stats / "vecnormalize.npz",
        "record": stats / "mt_gym.yml",
        "evaluations": folder / "evaluations.npz",
    }


def find_agent_dirs(root: str | Path, algos: tuple[str, ...], env_id: str) -> list[Path]:
    """Agent folders ``{root}/{algo}/{env_id}_{seed}/`` that hold a model, by algorithm (in the
    order of ``algos``) then seed."""
    found = []
    for algo in algos:
        folders = Path(root, algo).glob(f"{env_id}_*")
        found += sorted((p for p in folders if agent_files(p, env_id)["model"].is_file()),
                        key=lambda p: int(p.name.rsplit("_", 1)[1]))
    return found


@dataclass
class AgentInfo:
    """An agent folder's files and config, read without loading the model.

    Attributes
    ----------
    name : str
        ``{algo}-{seed}``.
    config : dict
        Its training record (``mt_gym.yml``).
    files : dict
        :func:`agent_files`.
    """

    name: str
    config: dict[str, Any]
    files: dict[str, Path]


def read_record(folder: str | Path, env_id: str) -> dict[str, Any]:
    """An agent folder's training record: ``mt_gym.yml``; in a folder that rl-baselines3-zoo
    trained, the algorithm, env, seed, hyperparameters and command of its ``args.yml``,
    ``config.yml`` and ``command.txt``; in a folder of mt_gym's older layout, ``config.yml``
    (which held it). Read with ``yaml.safe_load`` (:class:`~mt_gym.rl.zoo_format.ZooLoader`).

    Raises
    ------
    ValueError
        If the folder has neither, or the file is not a mapping with ``algo`` and ``seed``.
    """
    import yaml

    files = agent_files(folder, env_id)
    path = files["record"] if files["record"].is_file() else files["config"]
    if path == files["config"] and files["args"].is_file():  # trained by rl-baselines3-zoo
        from .zoo_format import load_zoo_yaml

        args = load_zoo_yaml(files["args"])
        command = files["command"].read_text(encoding="utf-8").strip() \
            if files["command"].is_file() else ""
        return {"algo": args["algo"], "env_id": args["env"], "seed": args["seed"],
                "hyperparams": load_zoo_yaml(files["config"]), "command": command}
    if not path.is_file():
        raise ValueError(f"agent folder {folder}: missing training record {files['record']}")
    try:
        record = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not a training record ({exc}); convert the folder with "
                         f"python baselines/zoo_export.py") from None
    if not isinstance(record, dict) or not {"algo", "seed"} <= set(record):
        raise ValueError(f"{path}: not a training record (needs algo and seed)")
    return record


def read_agent_info(folder: str | Path, env_id: str) -> AgentInfo:
    """The :class:`AgentInfo` of ``folder``.

    Raises
    ------
    ValueError
        If the folder has no training record (:func:`read_record`).
    """
    record = read_record(folder, env_id)
    return AgentInfo(f"{record.get('algo', '?')}-{record.get('seed', '?')}", record,
                     agent_files(folder, env_id))


def zoo_hyperparams(section: dict[str, Any]) -> dict[str, Any]:
    """A hyperparameter section as rl-baselines3-zoo writes it to ``config.yml``:
    ``policy_kwargs`` in its Python string form (a mapping with ``activation_fn: tanh``, as
    older mt_gym files had it, is converted), everything else as written."""
    from .zoo_format import ACTIVATIONS, python_kwargs_source

    out = dict(section)
    pk = out.get("policy_kwargs")
    if isinstance(pk, dict):
        pk = dict(pk)
        act = pk.get("activation_fn")
        if isinstance(act, str):
            name = act.removeprefix("nn.")
            pk["activation_fn"] = ACTIVATIONS.get(name.lower(), name)
        out["policy_kwargs"] = python_kwargs_source(pk)
    return out


def zoo_args(record: dict[str, Any]) -> dict[str, Any]:
    """The ``args.yml`` rl-baselines3-zoo's ``train.py`` would have written for the run of
    ``record``: its arguments (:data:`mt_gym.rl.zoo_format.ZOO_TRAIN_ARGS`) with the run's
    algorithm, env, seed, budget, hyperparameter file and folders."""
    from .zoo_format import ZOO_TRAIN_ARGS

    args = record.get("args") or {}
    out = dict(ZOO_TRAIN_ARGS)
    out.update(algo=record["algo"], env=record.get("env_id", args.get("env_id")),
               seed=int(record["seed"]), gym_packages=["mt_gym"],
               conf_file=record.get("hyperparams_file"),
               n_timesteps=int(args.get("n_timesteps") or -1),
               # save_dir: the name of out_dir in the records of older runs
               log_folder=str(args.get("out_dir") or args.get("save_dir") or out["log_folder"]),
               eval_freq=int(args.get("eval_freq", out["eval_freq"])),
               progress=bool(args.get("progress", out["progress"])),
               verbose=int(args.get("verbose", out["verbose"])))
    return out


#: The fields of a training record that hold paths, at its top and under ``args``
#: (:class:`mt_gym.rl.training.TrainConfig`), and those of the zoo's ``args.yml``.
RECORD_PATHS = ("hyperparams_file", "run_dir")
RECORD_ARGS_PATHS = ("hyperparams", "runs_dir", "out_dir", "save_dir", "resume")
ZOO_ARGS_PATHS = ("conf_file", "log_folder", "trained_agent", "tensorboard_log",
                  "optimization_log_path")


def relative_record(record: dict[str, Any], root: str | Path | None = None) -> dict[str, Any]:
    """A training record with its paths and its command line named relative to ``root``
    (default: the working directory of the command), the rule of :mod:`mt_gym.record_paths`;
    a record that follows it already comes back equal."""
    from ..record_paths import recorded_command, recorded_path

    out = dict(record)
    for key in RECORD_PATHS:
        if isinstance(out.get(key), str):
            out[key] = recorded_path(out[key], root)
    if isinstance(out.get("args"), dict):
        out["args"] = {k: recorded_path(v, root) if k in RECORD_ARGS_PATHS and isinstance(v, str)
                       else v for k, v in out["args"].items()}
    if isinstance(out.get("command"), str):
        out["command"] = recorded_command(out["command"], root)
    return out


def relativise_agent_folder(folder: str | Path, env_id: str, root: str | Path) -> list[Path]:
    """Name the paths of an agent folder's records (``mt_gym.yml``, ``args.yml``,
    ``command.txt``) relative to ``root``, the working directory the agent was trained in, as
    :func:`relative_record` names them at training time now; return the files changed.

    Only those fields change; every other value is read and written back as it is, and the
    model, its statistics and ``config.yml`` are not touched. Idempotent.
    """
    import yaml

    from ..outputs import write_text_atomic
    from ..record_paths import recorded_command, recorded_path
    from .zoo_format import dump_zoo_yaml, load_zoo_yaml

    files = agent_files(folder, env_id)
    changed = []
    if files["record"].is_file():
        record = yaml.safe_load(files["record"].read_text(encoding="utf-8"))
        relative = relative_record(record, root)
        if relative != record:
            write_text_atomic(files["record"], yaml.safe_dump(relative, sort_keys=False))
            changed.append(files["record"])
    if files["args"].is_file():
        args = load_zoo_yaml(files["args"])
        relative = {k: recorded_path(v, root) if k in ZOO_ARGS_PATHS and isinstance(v, str) else v
                    for k, v in args.items()}
        if relative != args:
            dump_zoo_yaml(relative, files["args"])
            changed.append(files["args"])
    if files["command"].is_file():
        text = files["command"].read_text(encoding="utf-8")
        relative_text = recorded_command(text, root)
        if relative_text != text:
            write_text_atomic(files["command"], relative_text)
            changed.append(files["command"])
    return changed


def write_zoo_files(folder: str | Path, env_id: str, record: dict[str, Any]) -> None:
    """Write the zoo's ``config.yml``, ``args.yml`` and ``command.txt`` and mt_gym's
    ``mt_gym.yml`` of an agent folder from its training record (atomically, each)."""
    import yaml

    from ..outputs import write_text_atomic
    from .zoo_format import dump_zoo_yaml

    files = agent_files(folder, env_id)
    files["config"].parent.mkdir(parents=True, exist_ok=True)
    dump_zoo_yaml(zoo_hyperparams(record["hyperparams"]), files["config"])
    dump_zoo_yaml(zoo_args(record), files["args"])
    write_text_atomic(files["command"], str(record.get("command", "")) + "\n")
    write_text_atomic(files["record"], yaml.safe_dump(record, sort_keys=False))


#: The older ``mt-gym train`` put this rescaling under the ``env_wrapper`` list implicitly.
_IMPLICIT_RESCALE = "gymnasium.wrappers.RescaleAction to [-1, 1]"


def explicit_action_wrapper(record: dict[str, Any]) -> dict[str, Any]:
    """A record of the older ``mt-gym train``, which rescaled actions from ``[-1, 1]²``
    under the ``env_wrapper`` list without listing it (``action_wrapper`` in the record), with
    that map made explicit: a policy without an action wrapper of its own gets
    ``SymmetricExcitation``, the same map, as its first wrapper. (``SignedExcitation`` over
    that rescaling is the self-contained ``SignedExcitation`` of now.)"""
    import copy

    from .wrappers import ACTION_WRAPPERS

    if record.get("action_wrapper") != _IMPLICIT_RESCALE:
        return record
    record = copy.deepcopy(record)
    hp = record.setdefault("hyperparams", {})
    entries = hp.get("env_wrapper") or []
    entries = entries if isinstance(entries, list) else [entries]
    names = [e if isinstance(e, str) else next(iter(e)) for e in entries]
    if not any(n in ACTION_WRAPPERS for n in names):
        hp["env_wrapper"] = ["mt_gym.rl.wrappers.SymmetricExcitation", *entries]
    return record


def convert_agent_folder(folder: str | Path, env_id: str) -> bool:
    """Bring an agent folder to the layout of the module docstring; return whether anything
    changed. Idempotent.

    A folder of the older layout has mt_gym's record in ``config.yml``: it moves to
    ``mt_gym.yml`` and the zoo's files are written from it. A missing ``vecnormalize.npz`` is
    written from ``vecnormalize.pkl``, which means unpickling it: run this only on agent
    folders you trust (your own training output, the shipped agents).
    """
    from .zoo_format import load_zoo_yaml

    files = agent_files(folder, env_id)
    changed = False
    if not files["record"].is_file():
        record = read_record(folder, env_id)
        if files["args"].is_file():  # trained by rl-baselines3-zoo: keep its files as they are
            import yaml

            from ..outputs import write_text_atomic

            write_text_atomic(files["record"], yaml.safe_dump(record, sort_keys=False))
        else:  # mt_gym's older layout: the record in config.yml
            write_zoo_files(folder, env_id, explicit_action_wrapper(record))
        changed = True
    elif not (files["config"].is_file() and files["args"].is_file()):
        write_zoo_files(folder, env_id, read_record(folder, env_id))
        changed = True
    load_zoo_yaml(files["config"])  # readable by the zoo's format
    if files["vecnormalize"].is_file() and not files["vecnormalize_npz"].is_file():
        import pickle

        from .safe_load import save_normalization

        with open(files["vecnormalize"], "rb") as f:
            vec_normalize = pickle.load(f)  # noqa: S301 - trusted folders only, see docstring
        save_normalization(vec_normalize, files["vecnormalize_npz"])
        changed = True
    return changed


def run_files(run_dir: str | Path) -> dict[str, Path]:
    """Paths of the files of a run folder (module docstring); they need not exist."""
    run_dir = Path(run_dir)
    names = {"config": "config.yml", "evaluations": "evaluations.npz",
             "best_model": "best_model.zip", "best_vecnormalize": "best_vecnormalize.pkl",
             "best": "best.json", "final_model": "final_model.zip",
             "final_vecnormalize": "final_vecnormalize.pkl", "checkpoint": "checkpoint",
             "tb": "tb"}
    return {key: run_dir / name for key, name in names.items()}


def checkpoint_files(run_dir: str | Path) -> dict[str, Path]:
    """The folder of a run's checkpoint (what ``--resume`` continues from) and its
    ``progress.json``, which names the checkpoint's other files (:mod:`mt_gym.rl.checkpoint`)."""
    folder = run_files(run_dir)["checkpoint"]
    return {"folder": folder, "progress": folder / "progress.json"}


def run_dirs(runs_dir: str | Path, env_id: str, algo: str, seed: int) -> list[Path]:
    """The run folders of ``env_id``, ``algo`` and ``seed`` in ``runs_dir``, oldest first."""
    return sorted(Path(runs_dir).glob(f"{env_id}__{algo}__{seed}__*"),
                  key=lambda p: int(p.name.rsplit("__", 1)[1]))
