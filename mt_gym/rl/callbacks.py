"""Training callbacks: periodic validation on the fixed validation set, and checkpoints that
``--resume`` continues from. Everything is written atomically."""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ..benchmark.episodes import score_states
from ..cost import BenchmarkCost
from ..ids import ENV_ID
from ..outputs import atomic_path, file_digest, write_text_atomic
from .checkpoint import save_checkpoint
from .env_factory import make_eval_env
from .loading import TrainedAgent
from .wrappers import action_kwargs
from .zoo import run_files

__all__ = ["EVAL_SEED", "best_digests"]


def save_model_atomic(model: Any, path: str | Path) -> None:
    """``model.save`` to ``path`` (``.zip``) through a temporary file."""
    atomic_path(path, model.save)  # the temporary name has a suffix: SB3 keeps it as is


def save_vecnormalize_atomic(venv: Any, path: str | Path) -> None:
    """``VecNormalize.save`` to ``path`` (``.pkl``, for rl-baselines3-zoo and ``--resume``) and
    its statistics as plain arrays next to it (``.npz``, what mt_gym's loader reads), each
    through a temporary file (no-op for ``None``)."""
    if venv is not None:
        from .safe_load import save_normalization

        atomic_path(path, venv.save)
        npz = Path(path).with_suffix(".npz")
        atomic_path(npz, lambda tmp: save_normalization(venv, tmp))


def digests(files: dict[str, Path], keys: tuple[str, ...]) -> dict[str, str | None]:
    """SHA-256 of the files ``files[key]`` (``None``: absent): recorded after a set of files
    is written, so that a reader can tell whether they are all one step's."""
    return {key: file_digest(files[key]) if files[key].is_file() else None for key in keys}


def best_digests(files: dict[str, Path]) -> dict[str, str | None]:
    """:func:`digests` of the run's best model and its statistics (``best.json``)."""
    return digests(files, ("best_model", "best_vecnormalize"))


#: Seed of the validation env: a tracking agent meets the same references at every validation.
EVAL_SEED = 0


def evaluate_agent(agent: TrainedAgent, states: np.ndarray, env_kwargs: dict[str, Any],
                   cost: BenchmarkCost, env_id: str = ENV_ID, plants: str = "nominal",
                   ) -> dict[str, np.ndarray]:
    """Roll ``agent`` out from each state on the validation env of ``env_id``
    (:func:`mt_gym.rl.env_factory.make_eval_env`: the plain env, with the reference of a
    tracking agent, and with ``plants="training"`` the training env's plant randomisation),
    seeded :data:`EVAL_SEED`: return, length, ``J``, success (scored by
    :func:`mt_gym.benchmark.episodes.score_states`)."""
    env = make_eval_env(env_kwargs, env_id, plants)
    try:
        env.reset(seed=EVAL_SEED)
        return score_states(agent, states, env, cost)
    finally:
        env.close()


class ValidationCallback(BaseCallback):
    """Every ``eval_freq`` env steps, score the deterministic policy on the validation states.

    Logs ``eval/mean_J``, ``eval/success_rate`` and ``eval/mean_return`` (the plain env's
    reward, unshaped), appends to ``evaluations.npz`` (zoo keys ``timesteps``, ``results``,
    ``ep_lengths``, plus ``costs`` and ``successes``), and keeps the best policy so far
    (highest success rate, then lowest mean ``J``) as ``best_model.zip`` with its
    ``best_vecnormalize.pkl``.

    Parameters
    ----------
    run_dir : Path
        Folder of the run.
    states : ndarray, shape (n, 6)
        Validation initial states.
    env_kwargs : dict
        The run's env arguments (control period, horizon).
    eval_freq : int
        Env steps between evaluations (over all training envs).
    cost : BenchmarkCost
    env_wrapper : sequence of (str, dict)
        The training env's wrappers, names and arguments (their action map turns the policy's
        actions into excitations, :class:`mt_gym.rl.loading.TrainedAgent`).
    env_id : str
        The training env id: its validation env (:func:`evaluate_agent`).
    plants : str
        ``"nominal"`` or ``"training"`` (:data:`mt_gym.rl.env_factory.VALIDATION_PLANTS`).
    """

    def __init__(self, run_dir: Path, states: np.ndarray, env_kwargs: dict[str, Any],
                 eval_freq: int, cost: BenchmarkCost, verbose: int = 0,
                 env_wrapper: Sequence[tuple[str, dict[str, Any]]] = (),
                 env_id: str = ENV_ID, plants: str = "nominal") -> None:
        super().__init__(verbose)
        self.env_id = env_id
        self.plants = plants
        self.env_wrapper = tuple(name for name, _ in env_wrapper)
        self.action_kwargs = action_kwargs(env_wrapper)
        self.run_dir = Path(run_dir)
        self.states = np.asarray(states)
        self.env_kwargs = env_kwargs
        self.eval_freq = int(eval_freq)
        self.cost = cost
        self.history: dict[str, list[Any]] = {"timesteps": [], "results": [], "ep_lengths": [],
                                              "costs": [], "successes": []}
        self.best: tuple[float, float] = (-math.inf, -math.inf)
        self._last = 0
        # the model's update count at the last validation: a validation inside the last rollout
        # (PPO) or step (SAC) comes before its update, so it is not the final policy's
        self._updates: int | None = None

    def validated_final(self) -> bool:
        """Whether the last validation was of the policy as it is now (no update since)."""
        return bool(self.history["timesteps"]) \
            and self.history["timesteps"][-1] == self.num_timesteps \
            and self._updates == getattr(self.model, "_n_updates", None)

    # -- state for --resume --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"history": {k: np.asarray(v).tolist() for k, v in self.history.items()},
                "best": list(self.best), "last": self._last, "updates": self._updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.history = {k: list(v) for k, v in state["history"].items()}
        low, high = state["best"]
        self.best = (float(low), float(high))
        self._last = int(state["last"])
        self._updates = state.get("updates")

    # -- callback ------------------------------------------------------------------------------
    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.eval_freq:
            self._last = self.num_timesteps
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, np.ndarray]:
        vn = self.model.get_vec_normalize_env()
        agent = TrainedAgent.from_training(self.model, vn, env_wrapper=self.env_wrapper,
                                           action_kwargs=self.action_kwargs)
        res = evaluate_agent(agent, self.states, self.env_kwargs, self.cost, self.env_id,
                             self.plants)
        self._updates = getattr(self.model, "_n_updates", None)
        h = self.history
        h["timesteps"].append(self.num_timesteps)
        h["results"].append(res["returns"].tolist())
        h["ep_lengths"].append(res["lengths"].tolist())
        h["costs"].append(res["costs"].tolist())
        h["successes"].append(res["successes"].tolist())
        mean_j, rate = float(res["costs"].mean()), float(res["successes"].mean())
        self.logger.record("eval/mean_J", mean_j)
        self.logger.record("eval/success_rate", rate)
        self.logger.record("eval/mean_return", float(res["returns"].mean()))
        self.logger.dump(self.num_timesteps)
        files = run_files(self.run_dir)
        self.save_evaluations(files["evaluations"])
        score = (rate, -mean_j)
        if score > self.best:
            self.best = score
            save_model_atomic(self.model, files["best_model"])
            save_vecnormalize_atomic(vn, files["best_vecnormalize"])
            # last, with the digests of the pair: a kill between the two files is detectable
            write_text_atomic(files["best"], json.dumps(
                {"timesteps": self.num_timesteps, "success_rate": rate, "mean_J": mean_j,
                 "sha256": best_digests(files)}))
        if self.verbose:
            print(f"[eval] t={self.num_timesteps} success={rate:.2f} mean J={mean_j:.5f}")
        return res

    def save_evaluations(self, path: Path) -> None:
        h = self.history
        arrays = {k: np.asarray(v, dtype=np.int64 if k in ("timesteps", "ep_lengths")
                                else np.float64) for k, v in h.items()}

        def write(tmp: str) -> None:
            with open(tmp, "wb") as f:
                # numpy's stub: mypy matches **arrays against allow_pickle: bool as well
                np.savez(f, **arrays)  # type: ignore[arg-type]

        atomic_path(path, write)


class CheckpointCallback(BaseCallback):
    """Every ``save_freq`` env steps, at the first rollout boundary after them (PPO: after a
    rollout's update, so ``save_freq`` a multiple of ``n_steps * n_envs`` saves exactly every
    ``save_freq`` steps; SAC: after a step's updates), write the checkpoint that ``--resume``
    continues from bit for bit (:func:`mt_gym.rl.checkpoint.save_checkpoint`), with the
    validation callback's state and its own.
    """

    def __init__(self, run_dir: Path, save_freq: int, validation: ValidationCallback,
                 verbose: int = 0) -> None:
        super().__init__(verbose)
        self.run_dir = Path(run_dir)
        self.save_freq = int(save_freq)
        self.validation = validation
        self._last = 0
        self.wall_offset = 0.0  # wall time [s] of the run before this process (resume)
        self._start = time.time()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # Between two rollouts the algorithm's state is whole: no half-collected rollout, the
        # last update done, _last_obs the env's current observation.
        if self.num_timesteps - self._last >= self.save_freq:
            self._last = self.num_timesteps
            self.save()

    def save(self) -> None:
        save_checkpoint(self.run_dir, self.model, {
            "validation": copy.deepcopy(self.validation.state_dict()),
            "checkpoint_last": self._last,
            "wall_time": self.wall_offset + time.time() - self._start})
