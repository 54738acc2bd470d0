"""The folder layout of runs and agents (rl-baselines3-zoo's), written down once.

Agent folder::

    {root}/{algo}/{env_id}_{seed}/
        {env_id}.zip                 SB3 model (policy in [-1, 1]² actions)
        {env_id}/config.yml          hyperparameters, arguments, versions, budget
        {env_id}/vecnormalize.pkl    observation statistics (if normalised)
        evaluations.npz              validation curve during training

Run folder (``mt-gym train``, :func:`run_files`)::

    {runs_dir}/{env_id}__{algo}__{seed}__{start [ns]}/   created exclusively (files.make_unique_dir)
        config.yml                          the run's arguments, budget and result
        evaluations.npz                     validation curve
        best_model.zip, best_vecnormalize.pkl, best.json    best on validation so far
        final_model.zip, final_vecnormalize.pkl             at the end of the budget
        checkpoint/model.zip, vecnormalize.pkl, replay_buffer.pkl, progress.json
        tb/                                 TensorBoard logs

Reading an agent's ``config.yml`` needs only PyYAML (``yaml.safe_load``), no torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["AgentInfo", "agent_dir", "agent_files", "find_agent_dirs", "read_agent_info",
           "run_files", "checkpoint_files"]

#: The algorithms of the shipped agents and of ``mt-gym train``.
ALGOS = ("ppo", "sac")


def agent_dir(root: str | Path, algo: str, env_id: str, seed: int) -> Path:
    """``{root}/{algo}/{env_id}_{seed}``: where an agent is exported and looked up."""
    return Path(root, algo, f"{env_id}_{seed}")


def agent_files(folder: str | Path, env_id: str) -> dict[str, Path]:
    """Paths of the files of an agent folder (module docstring); they need not exist."""
    folder = Path(folder)
    return {
        "model": folder / f"{env_id}.zip",
        "config": folder / env_id / "config.yml",
        "vecnormalize": folder / env_id / "vecnormalize.pkl",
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
        Its ``config.yml``.
    files : dict
        :func:`agent_files`.
    """

    name: str
    config: dict[str, Any]
    files: dict[str, Path]


def read_agent_info(folder: str | Path, env_id: str) -> AgentInfo:
    """The :class:`AgentInfo` of ``folder``.

    Raises
    ------
    ValueError
        If the folder has no config file.
    """
    import yaml

    files = agent_files(folder, env_id)
    if not files["config"].is_file():
        raise ValueError(f"agent folder {folder}: missing config file {files['config']}")
    config = yaml.safe_load(files["config"].read_text(encoding="utf-8"))
    return AgentInfo(f"{config.get('algo', '?')}-{config.get('seed', '?')}", config, files)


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
    """Paths of the files of a run's checkpoint (what ``--resume`` continues from)."""
    folder = run_files(run_dir)["checkpoint"]
    return {"model": folder / "model.zip", "vecnormalize": folder / "vecnormalize.pkl",
            "replay_buffer": folder / "replay_buffer.pkl", "progress": folder / "progress.json"}


def run_dirs(runs_dir: str | Path, env_id: str, algo: str, seed: int) -> list[Path]:
    """The run folders of ``env_id``, ``algo`` and ``seed`` in ``runs_dir``, oldest first."""
    return sorted(Path(runs_dir).glob(f"{env_id}__{algo}__{seed}__*"),
                  key=lambda p: int(p.name.rsplit("__", 1)[1]))
