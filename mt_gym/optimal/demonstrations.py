"""The optimal-control solutions as a Minari dataset of demonstrations (extra ``imitation``).

Each successful solve (:class:`~mt_gym.optimal.OptimalResult`) is one episode of
``AgonistAntagonist-v0``: the env's observations of the solver's states (``N + 1``, float32,
as the env scales and clips them), the excitations held over each period (float32), and the
reward ``-ℓ_k`` of :class:`mt_gym.cost.BenchmarkCost` (as
:class:`mt_gym.benchmark.cost_reward.CostReward` gives it), so that an episode's return is
``-J*``. The episodes never terminate and are truncated at the horizon.

The states are the solver's, each period re-checked with the numpy exact step (its
``max_defect``), not a replay of the excitations through the env: the plant is unstable, so an
open-loop replay would amplify round-off by ``exp(19.2 t)``.

``ref_max_score`` is the mean return of the episodes (``-J*`` averaged); ``ref_min_score`` the
mean return of uniformly random excitations from the same starts through the env (each
episode's draws seeded), so that ``minari.get_normalized_score`` is 1 at the optimum and 0 at
random excitations.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..cost import BenchmarkCost
from ..evaluation import rollout
from ..ids import ENV_ID
from ..plant import PlantParams
from ..task import TerminationLimits, observation_bounds, observation_scale, to_observation
from .result import OptimalResult

__all__ = ["DATASET_ID", "load_dataset", "write_dataset"]

#: The dataset's id (Minari's ``namespace/env/name-vN``).
DATASET_ID = "mt_gym/agonist-antagonist/optimal-v0"


@contextmanager
def _datasets_root(root: str | Path) -> Iterator[None]:
    """Minari reads its root from ``MINARI_DATASETS_PATH`` when it opens a path; set it for
    the calls inside only."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH")
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


class _Uniform:
    """Uniformly random excitations from a seeded action space, behind SB3's ``predict``."""

    def __init__(self, space: gym.spaces.Space, seed: int) -> None:
        self.space = space
        space.seed(seed)

    def predict(self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True
                ) -> tuple[np.ndarray, None]:
        return np.asarray(self.space.sample()), None


def random_returns(starts: np.ndarray, seed: int, cost: BenchmarkCost | None = None
                   ) -> np.ndarray:
    """The return ``-J`` of uniformly random excitations from each start (episode ``k``'s
    action space seeded with ``seed + k``), on the plain env at 10 ms, scored by ``cost`` as
    the benchmark scores an episode (:meth:`BenchmarkCost.of_trajectory`)."""
    cost = BenchmarkCost() if cost is None else cost
    env = gym.make(ENV_ID)
    returns = [-cost.of_trajectory(rollout(env, _Uniform(env.action_space, seed + k),
                                           options={"state": x0}))
               for k, x0 in enumerate(starts)]
    env.close()
    return np.array(returns)


def _episode(result: OptimalResult, cost: BenchmarkCost, scale: np.ndarray,
             high: np.ndarray) -> Any:
    from minari.data_collector import EpisodeBuffer

    e, u = result.states[:, 0], result.excitations
    rewards = -cost.stage(e[:-1], e[1:], u[:, 0], u[:, 1], result.control_dt)
    n = len(u)
    return EpisodeBuffer(observations=to_observation(result.states, scale, high),
                         actions=u.astype(np.float32), rewards=list(rewards),
                         terminations=[False] * n, truncations=[False] * (n - 1) + [True])


def write_dataset(results: list[OptimalResult], root: str | Path, seed: int,
                  dataset_id: str = DATASET_ID, cost: BenchmarkCost | None = None,
                  params: PlantParams | None = None) -> Any:
    """Write the successful ``results`` as the Minari dataset ``dataset_id`` under ``root`` (the
    module docstring) and return it (a ``minari.MinariDataset``); ``seed`` seeds the random
    excitations of ``ref_min_score``.

    Raises
    ------
    ValueError
        If no result succeeded, or ``root`` already holds the dataset.
    """
    import minari

    cost = BenchmarkCost() if cost is None else cost
    ok = [r for r in results if r.success]
    if not ok:
        raise ValueError("demonstrations: no successful optimal solution to write")
    params = PlantParams() if params is None else params
    scale, high = observation_scale(params), observation_bounds(TerminationLimits())
    episodes = [_episode(r, cost, scale, high) for r in ok]
    starts = np.array([r.initial_state for r in ok])
    with _datasets_root(root):
        if dataset_id in minari.list_local_datasets():
            raise ValueError(f"root: {root} already holds {dataset_id}; remove it or give "
                             "another --minari-dir")
        with warnings.catch_warnings():
            # it asks for a code link and an e-mail, which a local dataset does not have
            warnings.filterwarnings("ignore", message="`(code_permalink|author_email)` is set",
                                    category=UserWarning)
            return minari.create_dataset_from_buffers(
                dataset_id, episodes, env=ENV_ID, eval_env=ENV_ID,
                algorithm_name="optimal control (IPOPT)", author="The mt_gym developers",
                ref_max_score=float(np.mean([sum(ep.rewards) for ep in episodes])),
                ref_min_score=float(np.mean(random_returns(starts, seed, cost))),
                description=__doc__.split("\n\n")[1].replace("\n", " "),
                requirements=["mt_gym"])


def load_dataset(root: str | Path, dataset_id: str = DATASET_ID) -> Any:
    """The dataset :func:`write_dataset` wrote under ``root`` (``minari.load_dataset``)."""
    import minari

    with _datasets_root(root):
        return minari.load_dataset(dataset_id)
