"""Trained agents behind ``predict()``: load one from its zoo-layout folder
(:mod:`mt_gym.rl.zoo`) and evaluate it on the plain env like any analytic controller. A
:class:`TrainedAgent` is what the benchmark's agent hook takes
(:class:`mt_gym.benchmark.agents.ScoredAgent`).

Loading runs SB3's and pickle's deserialisers: load agents from trusted sources only (the
zip and the ``.pkl`` can execute code, as for any SB3 model).
"""

from __future__ import annotations

import pickle
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from . import ENV_ID
from .zoo import ALGOS, agent_files, find_agent_dirs

if TYPE_CHECKING:
    from ..benchmark.robustness import RobustnessConfig

__all__ = ["TrainedAgent", "load_agent", "load_agents"]


@dataclass
class TrainedAgent:
    """An SB3 model with its observation normalisation and action rescaling, acting on the
    plain env (observations as the env gives them, actions in ``[0, 1]²``).

    Attributes
    ----------
    model : stable_baselines3 BaseAlgorithm
    obs_mean, obs_var : ndarray or None
        ``VecNormalize`` running statistics, or ``None`` without normalisation.
    clip_obs, epsilon : float
        ``VecNormalize`` settings.
    name : str
        Label used by the benchmark (``ppo-1``).
    config : dict
        The agent's ``config.yml`` (empty for an agent made from a live model).
    """

    model: Any
    obs_mean: NDArray[np.float64] | None = None
    obs_var: NDArray[np.float64] | None = None
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    name: str = "agent"
    config: dict[str, Any] | None = None
    signed: bool = False
    """whether the policy acts through :class:`mt_gym.rl.wrappers.SignedExcitation`"""
    files: dict[str, Path] = field(default_factory=dict)
    """the files of its folder (:func:`mt_gym.rl.zoo.agent_files`; empty for a live model)"""

    @classmethod
    def from_training(cls, model: Any, vec_normalize: Any | None, name: str = "agent",
                      ) -> TrainedAgent:
        """Wrap a live model and (a snapshot of) its ``VecNormalize`` statistics."""
        signed = model.action_space.shape == (1,)
        if vec_normalize is None or not getattr(vec_normalize, "norm_obs", False):
            return cls(model, name=name, signed=signed)
        rms = vec_normalize.obs_rms
        return cls(model, np.array(rms.mean, dtype=np.float64), np.array(rms.var, np.float64),
                   float(vec_normalize.clip_obs), float(vec_normalize.epsilon), name,
                   signed=signed)

    def normalize(self, observation: ArrayLike) -> NDArray[np.float32]:
        """The observation as the policy saw it in training."""
        obs = np.asarray(observation, dtype=np.float64)
        if self.obs_mean is not None:
            obs = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                          -self.clip_obs, self.clip_obs)
        return obs.astype(np.float32)

    def predict(self, observation: ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """Excitations in ``[0, 1]²`` for env observations (one or a batch), SB3's signature."""
        action, _ = self.model.predict(self.normalize(observation), deterministic=deterministic)
        if self.signed:
            from .wrappers import SignedExcitation

            u = SignedExcitation.excitations(action)
        else:
            u = np.clip(0.5 * (np.asarray(action, dtype=np.float64) + 1.0), 0.0, 1.0)
        return u.astype(np.float32), None

    def signed_excitation_gradient(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``∂w/∂obs`` of the signed excitation ``w = u1 - u2`` that :meth:`predict` applies
        to one env observation, by torch autograd through the same maps: the normalisation
        (:meth:`normalize`, with its clip), the deterministic policy (PPO's Gaussian mean,
        SAC's ``tanh``-squashed mean) and the action clip to ``[-1, 1]``.

        Raises
        ------
        ValueError
            For an agent without the signed action (:attr:`signed` false).
        """
        import torch

        if not self.signed:
            raise ValueError(f"{self.name}: signed_excitation_gradient needs a signed agent "
                             "(one action w, mt_gym.rl.wrappers.SignedExcitation)")
        policy = self.model.policy
        policy.set_training_mode(False)
        obs = torch.tensor(np.asarray(observation, dtype=np.float32).reshape(1, -1),
                           requires_grad=True)
        x = obs
        if self.obs_mean is not None:
            mean = torch.as_tensor(self.obs_mean, dtype=torch.float32)
            std = torch.sqrt(torch.as_tensor(self.obs_var + self.epsilon, dtype=torch.float32))
            x = torch.clamp((x - mean) / std, -self.clip_obs, self.clip_obs)
        w = torch.clamp(policy._predict(x, deterministic=True)[..., 0], -1.0, 1.0)
        (grad,) = torch.autograd.grad(w.sum(), obs)
        return grad.detach().numpy()[0].astype(np.float64)


def load_agent(folder: str | Path, env_id: str = ENV_ID, name: str | None = None) -> TrainedAgent:
    """Load the agent stored in ``folder`` (zoo layout, module docstring), on the CPU.

    Parameters
    ----------
    folder : str or Path
        ``agents/{algo}/{env_id}_{seed}``.
    env_id : str
    name : str, optional
        Label; defaults to ``{algo}-{seed}`` from the config.

    Raises
    ------
    ValueError
        If the folder lacks the model or its config, or the config names an unknown algorithm.
    """
    from stable_baselines3 import PPO, SAC

    files = agent_files(folder, env_id)
    for key in ("model", "config"):
        if not files[key].is_file():
            raise ValueError(f"agent folder {folder}: missing {key} file {files[key]}")
    with open(files["config"], encoding="utf-8") as f:
        config = yaml.safe_load(f)
    algo = str(config.get("algo", "")).lower()
    if algo not in ALGOS:
        raise ValueError(f"agent folder {folder}: config algo {algo!r} is not one of {ALGOS}")
    model = {"ppo": PPO, "sac": SAC}[algo].load(files["model"], device="cpu")
    label = name if name is not None else f"{algo}-{config.get('seed', '?')}"
    vn = None
    if files["vecnormalize"].is_file():
        with open(files["vecnormalize"], "rb") as f:
            vn = pickle.load(f)  # noqa: S301 - trusted agent files, see module docstring
    agent = TrainedAgent.from_training(model, vn, label)
    agent.config = config
    agent.files = files
    return agent


def load_agents(root: str | Path, algos: tuple[str, ...] = ALGOS, env_id: str = ENV_ID,
                threads: int | None = None, select: Callable[[str, str], bool] | None = None,
                skip_broken: bool = False) -> list[TrainedAgent]:
    """Every agent of ``algos`` for ``env_id`` found under ``root`` (zoo layout), by algorithm
    then seed: the benchmark's agent hook. ``root`` '' gives none.

    Parameters
    ----------
    threads : int, optional
        torch's CPU threads, set once some agent is found.
    select : callable, optional
        ``select(algo, seed)`` (the seed as in the folder name): load only those.
    skip_broken : bool
        Warn about and skip a folder that fails to load (e.g. an agent still exporting).
    """
    folders = find_agent_dirs(root, algos, env_id) if root else []
    if select is not None:
        folders = [f for f in folders if select(f.parent.name, f.name.rsplit("_", 1)[1])]
    if folders and threads is not None:
        import torch

        torch.set_num_threads(threads)
    agents = []
    for folder in folders:
        try:
            agents.append(load_agent(folder, env_id))
        except (ValueError, OSError, KeyError) as exc:
            if not skip_broken:
                raise
            warnings.warn(f"skipping agent {folder}: {exc!r}", stacklevel=2)
    return agents


def robustness_agents(config: RobustnessConfig) -> dict[str, list[TrainedAgent]]:
    """The agents ``config`` selects for the robustness benchmark, per env id: those of the
    nominal plant and, with ``config.randomized``, those of the randomised one."""
    from ..benchmark.robustness.conditions import RANDOMIZED_ENV_ID

    env_ids = [ENV_ID] + ([RANDOMIZED_ENV_ID] if config.randomized else [])
    out = {}
    for env_id in env_ids:
        suffix = "-rand" if env_id == RANDOMIZED_ENV_ID else ""
        out[env_id] = load_agents(
            config.agents_dir, config.algos, env_id, threads=config.threads, skip_broken=True,
            select=lambda algo, seed, s=suffix: config.selects(f"{algo}{s}-{seed}", algo + s))
    return out
