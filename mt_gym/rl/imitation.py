r"""Behaviour cloning and DAgger with the optimal-control solutions as the expert, on a
stable-baselines3 policy.

The expert is :class:`~mt_gym.optimal.OptimalControlProblem` (the benchmark's ``J`` over 3 s,
IPOPT warm-started from the switched LQR): from a physical state ``x`` its label is the signed
excitation ``w* = u1 - u2`` of the optimum's first period. The optimum hardly co-activates (its
co-activation is 0.00025 s of effort on the benchmark), so the signed form loses nothing that
matters, and the student is a policy on :class:`~mt_gym.rl.wrappers.SignedExcitation`.

* **Behaviour cloning** fits the student to the pairs ``(observation, w*)`` along the optimal
  trajectories from the training starts (:func:`training_starts`, drawn from their own seed,
  so disjoint from the benchmark's and the selection set's cases).
* **DAgger** (Ross et al. 2011) then rolls the student out from fresh training starts, asks
  the expert for ``w*`` at states the student visited (a solve from each), adds those pairs and
  fits again, so that the student learns to recover from its own mistakes.

The student is the actor of a stable-baselines3 ``PPO`` ``MlpPolicy`` (tanh layers) on the env's
own observations (already scaled, :func:`mt_gym.task.observation_scale`): a model plain SB3
loads and PPO can train further (a warm start). Its mean is fitted by a loss that handles the
excitation clip honestly: a label at a bound (``|w*| = 1``) is met by any output beyond it, so
only the side inside is penalised. It is centred like the JAX trainers' networks
(:meth:`mt_gym.controllers.MLPPolicy.centred`): its output bias is moved so that it gives
``w = 0`` at the target at rest, which then stays the loop's equilibrium. :func:`export_student`
gives the same function as an :class:`~mt_gym.controllers.MLPPolicy` (numpy, no torch), the form
in which ``mt-gym benchmark``, ``robustness`` and ``certify`` score it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..benchmark.cases import random_states
from ..controllers.mlp import MLPPolicy
from ..evaluation import rollout
from ..ids import ENV_ID
from ..optimal import OptimalControlProblem, OptimalResult, solve_batch
from ..plant import PlantParams
from ..task import TerminationLimits, observation_bounds, observation_scale, to_observation
from .wrappers import SignedExcitation

__all__ = ["IMITATION_SEED", "DAggerConfig", "OptimalExpert", "clipped_loss", "dagger", "demonstration_pairs",
           "export_student", "fit_student", "make_student", "training_starts"]

#: Seed of :func:`training_starts` (the benchmark's is 20260, the selection set's 778).
IMITATION_SEED = 779


def training_starts(n: int, seed: int = IMITATION_SEED, params: PlantParams | None = None
                    ) -> NDArray[np.float64]:
    """``n`` start states (n, 6) for demonstrations and DAgger: the first ``n // 2`` at rest
    with ``x̃1 ~ U(-0.13, 0.13)`` m, the others moving, drawn as the benchmark's ``random-k``
    cases (:func:`mt_gym.benchmark.cases.random_states`), all from ``default_rng(seed)``."""
    params = PlantParams() if params is None else params
    rng = np.random.default_rng(seed)
    rest = np.zeros((n // 2, 6))
    rest[:, 0] = rng.uniform(-0.13, 0.13, n // 2)
    moving = random_states(rng, n - n // 2, 0.12, 0.3, 0.3, params)
    return np.vstack([rest, *moving]) if moving else rest


def _signed(excitations: NDArray[np.float64]) -> NDArray[np.float64]:
    return excitations[..., 0] - excitations[..., 1]


class OptimalExpert:
    """The expert of the module docstring: ``w*`` at physical states, by one solve each.

    Parameters
    ----------
    problem : OptimalControlProblem, optional
        The benchmark's by default.
    cache_dir : str or Path, optional
        :func:`mt_gym.optimal.solve_batch`'s cache: a run that stops resumes from its solves.
    """

    def __init__(self, problem: OptimalControlProblem | None = None,
                 cache_dir: str | Path | None = None) -> None:
        self.problem = OptimalControlProblem() if problem is None else problem
        self.cache_dir = cache_dir
        self.solves = 0

    def solutions(self, states: NDArray[np.float64]) -> list[OptimalResult]:
        """The optimum from each state (``success=False`` where IPOPT failed)."""
        self.solves += len(states)
        return solve_batch(list(states), self.problem, cache_dir=self.cache_dir, progress=False)

    def label(self, states: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                         NDArray[np.bool_]]:
        """``(w*, solved)``: the first period's signed excitation from each state (n,), and
        where the solve succeeded (``w*`` is 0 where it did not)."""
        results = self.solutions(states)
        solved = np.array([r.success for r in results])
        w = np.array([_signed(r.excitations[0]) if r.success else 0.0 for r in results])
        return w, solved


def demonstration_pairs(results: list[OptimalResult], params: PlantParams | None = None,
                        limits: TerminationLimits | None = None
                        ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """``(observations (n, 6) float32, w* (n,))`` along the successful optimal trajectories:
    each period's observation of the state it starts from, and the excitation held over it."""
    params = PlantParams() if params is None else params
    scale, high = observation_scale(params), observation_bounds(limits or TerminationLimits())
    ok = [r for r in results if r.success]
    if not ok:
        raise ValueError("demonstrations: no successful optimal solution to learn from")
    obs = np.vstack([to_observation(r.states[:-1], scale, high) for r in ok])
    return obs, np.concatenate([_signed(r.excitations) for r in ok])


def make_student(seed: int, net_arch: tuple[int, ...] = (64, 64)) -> Any:
    """A stable-baselines3 ``PPO`` (``MlpPolicy``, tanh, on :class:`SignedExcitation` over the
    plain env) whose actor :func:`fit_student` fits; seeded, on the CPU."""
    import torch.nn as nn
    from stable_baselines3 import PPO

    env = SignedExcitation(gym.make(ENV_ID))
    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
               policy_kwargs={"net_arch": list(net_arch), "activation_fn": nn.Tanh})


def _actor(model: Any) -> Callable[[Any], Any]:
    policy = model.policy
    return lambda obs: policy.action_net(policy.mlp_extractor.forward_actor(obs))[..., 0]


def clipped_loss(output: Any, target: Any) -> Any:
    """Squared error of ``output`` against ``target`` where ``|target| < 1``; at a bound only the
    shortfall (an output beyond it is clipped to it by the env, so it is right)."""
    import torch

    inside = target.abs() < 1.0
    gap = torch.where(inside, output - target, torch.relu(1.0 - output * target.sign()))
    return gap.square().mean()


def fit_student(model: Any, observations: NDArray[np.float32], labels: NDArray[np.float64],
                epochs: int, batch_size: int = 256, learning_rate: float = 1e-3,
                seed: int = 0) -> list[float]:
    """Fit the student's mean to ``labels`` (:func:`clipped_loss`, Adam, minibatches in a
    seeded order), then centre it; returns the loss of each epoch."""
    import torch

    actor = _actor(model)
    params = [*model.policy.mlp_extractor.policy_net.parameters(),
              *model.policy.action_net.parameters()]
    optimiser = torch.optim.Adam(params, lr=learning_rate)
    obs = torch.as_tensor(observations, dtype=torch.float32)
    target = torch.as_tensor(labels, dtype=torch.float32)
    generator = torch.Generator().manual_seed(seed)
    losses = []
    for _ in range(epochs):
        order = torch.randperm(len(obs), generator=generator)
        total = 0.0
        for start in range(0, len(obs), batch_size):
            batch = order[start:start + batch_size]
            loss = clipped_loss(actor(obs[batch]), target[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        losses.append(total / len(obs))
    with torch.no_grad():
        model.policy.action_net.bias -= actor(torch.zeros(1, obs.shape[1]))
    return losses


def export_student(model: Any, control_dt: float = 0.01) -> MLPPolicy:
    """The student's deterministic action as an :class:`MLPPolicy`: the same layers in numpy
    (float64), on the observation as it comes (:meth:`MLPPolicy.on_observations`)."""
    layers = [m for m in model.policy.mlp_extractor.policy_net if hasattr(m, "weight")]
    layers.append(model.policy.action_net)
    weights = [m.weight.detach().double().numpy().T.copy() for m in layers]
    biases = [m.bias.detach().double().numpy().copy() for m in layers]
    return MLPPolicy.on_observations(weights, biases, control_dt)


@dataclass(frozen=True)
class DAggerConfig:
    """Settings of :func:`dagger`.

    Attributes
    ----------
    iterations : int
        DAgger rounds after behaviour cloning (0: behaviour cloning alone).
    episodes : int
        Student roll-outs per round, from fresh :func:`training_starts`.
    label_steps : tuple of int
        Periods of each roll-out at which the expert labels the visited state (before the
        episode ends).
    epochs, refit_epochs : int
        Epochs of the first fit and of each round's fit.
    batch_size : int
    learning_rate : float
    net_arch : tuple of int
    """

    iterations: int = 1
    episodes: int = 24
    label_steps: tuple[int, ...] = (0, 2, 4, 6, 8, 10, 14, 18, 24, 30, 40, 60, 100, 200)
    epochs: int = 150
    refit_epochs: int = 60
    batch_size: int = 256
    learning_rate: float = 1e-3
    net_arch: tuple[int, ...] = (64, 64)


def _visited(policy: MLPPolicy, starts: NDArray[np.float64], steps: tuple[int, ...]
             ) -> NDArray[np.float64]:
    """The physical states the policy visits at ``steps`` of its roll-outs on the plain env
    from ``starts`` (those it acts at before the episode ends)."""
    env = gym.make(ENV_ID)
    visited = []
    for x0 in starts:
        traj = rollout(env, policy, options={"state": x0}, max_steps=max(steps) + 1)
        visited += [traj.states[k] for k in steps if k < len(traj.actions)]
    env.close()
    return np.array(visited).reshape(-1, 6)


def dagger(seed: int, demonstrations: list[OptimalResult], expert: OptimalExpert,
           config: DAggerConfig = DAggerConfig(),
           on_round: Callable[[int, Any, dict[str, Any]], None] | None = None,
           ) -> tuple[Any, list[dict[str, Any]]]:
    """Behaviour cloning on ``demonstrations``, then ``config.iterations`` DAgger rounds.

    ``on_round(round, model, record)`` is called after each fit (round 0 is behaviour cloning),
    e.g. to export and score the student of that round. Returns the final SB3 model and one
    record per round (pairs, expert solves, their failures, the final loss).
    """
    params = expert.problem.params
    scale = observation_scale(params)
    high = observation_bounds(expert.problem.limits)
    obs, labels = demonstration_pairs(demonstrations, params, expert.problem.limits)
    model = make_student(seed, config.net_arch)
    losses = fit_student(model, obs, labels, config.epochs, config.batch_size,
                         config.learning_rate, seed)
    records = [{"round": 0, "pairs": len(labels), "expert_solves": 0, "failed_solves": 0,
                "loss": losses[-1]}]
    if on_round is not None:
        on_round(0, model, records[-1])
    for k in range(1, config.iterations + 1):
        # each seed and round rolls out from its own starts (the demonstrations' are seed 0's)
        starts = training_starts(config.episodes, seed=IMITATION_SEED + 1000 * (seed + 1) + k,
                                 params=params)
        states = _visited(export_student(model), starts, config.label_steps)
        w, solved = expert.label(states)
        obs = np.vstack([obs, to_observation(states[solved], scale, high)])
        labels = np.concatenate([labels, w[solved]])
        losses = fit_student(model, obs, labels, config.refit_epochs, config.batch_size,
                             config.learning_rate, seed + k)
        records.append({"round": k, "pairs": len(labels), "expert_solves": len(states),
                        "failed_solves": int((~solved).sum()), "loss": losses[-1]})
        if on_round is not None:
            on_round(k, model, records[-1])
    return model, records
