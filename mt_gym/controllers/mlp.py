"""A trained multilayer-perceptron policy evaluated in numpy, from an ``.npz`` of its weights.

The JAX-trained PPO (:mod:`mt_gym.jax.ppo`) exports its deterministic policy here, so that the
benchmark, the robustness run and the certification score it without JAX (or torch): the
weights are plain arrays in an ``.npz`` (read with ``allow_pickle=False``), not a pickled
object.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from .base import Policy, split_signed, warn_unless_period

__all__ = ["MLPPolicy"]

#: Bound of the normalised observation (as ``VecNormalize``'s ``clip_obs``).
_OBS_CLIP = 10.0


class MLPPolicy(Policy):
    """``w = clip(f(o) + o · s, -1, 1)`` with ``o = normalise(obs)``, ``(u1, u2) = (max(w, 0),
    max(-w, 0))``: ``f`` tanh layers and a linear output, ``s`` an optional linear skip (a
    state feedback the network corrects).

    Parameters
    ----------
    weights, biases : list of ndarray
        Layer ``i`` maps ``h`` to ``h @ weights[i] + biases[i]`` (tanh on all but the last).
    obs_mean, obs_var : ndarray, shape (6,)
        Observation statistics: the network sees ``clip((obs - mean)/sqrt(var + 1e-8), ±10)``.
    control_dt : float
        Control period [s] the policy was trained at.
    skip : ndarray, shape (6,), or None
        ``s``; ``None`` for none.
    """

    def __init__(self, weights: list[NDArray[np.float64]], biases: list[NDArray[np.float64]],
                 obs_mean: NDArray[np.float64], obs_var: NDArray[np.float64],
                 control_dt: float, skip: NDArray[np.float64] | None = None) -> None:
        if len(weights) != len(biases) or not weights:
            raise ValueError("MLPPolicy needs as many biases as weights, at least one layer")
        self.weights = [np.asarray(w, dtype=np.float64) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in biases]
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_var, dtype=np.float64)
        self.control_dt = float(control_dt)
        self.skip = None if skip is None else np.asarray(skip, dtype=np.float64)

    @classmethod
    def on_observations(cls, weights: list[NDArray[np.float64]],
                        biases: list[NDArray[np.float64]], control_dt: float,
                        skip: NDArray[np.float64] | None = None) -> MLPPolicy:
        """A network trained on the observation as the env gives it, unnormalised: mean 0 and
        a variance that makes the normalisation's divisor ``sqrt(var + 1e-8)`` one."""
        n = np.shape(weights[0])[0]
        return cls(weights, biases, np.zeros(n), np.full(n, 1.0 - 1e-8), control_dt, skip)

    @classmethod
    def load(cls, path: str | Path) -> MLPPolicy:
        """The policy an ``.npz`` holds (``w0, b0, w1, b1, ...``, ``obs_mean``, ``obs_var``,
        ``control_dt``, optionally ``skip``), read without pickle."""
        with np.load(path, allow_pickle=False) as data:
            n = sum(1 for k in data.files if k[0] == "w" and k[1:].isdigit())
            return cls([data[f"w{i}"] for i in range(n)], [data[f"b{i}"] for i in range(n)],
                       data["obs_mean"], data["obs_var"], float(data["control_dt"]),
                       data["skip"] if "skip" in data.files else None)

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` that :meth:`load` reads (its parent folder made if missing)."""
        arrays = {f"w{i}": w for i, w in enumerate(self.weights)}
        arrays.update({f"b{i}": b for i, b in enumerate(self.biases)})
        arrays.update(obs_mean=self.obs_mean, obs_var=self.obs_var,
                      control_dt=np.asarray(self.control_dt))
        if self.skip is not None:
            arrays["skip"] = self.skip
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        # numpy's stub: mypy matches **arrays against allow_pickle: bool as well
        np.savez(path, **arrays)  # type: ignore[arg-type]
        return path

    def _normalised(self, observations: ArrayLike) -> NDArray[np.float64]:
        return np.clip((np.asarray(observations, dtype=np.float64) - self.obs_mean)
                       / np.sqrt(self.obs_var + 1e-8), -_OBS_CLIP, _OBS_CLIP)

    def _network(self, h: NDArray[np.float64]) -> NDArray[np.float64]:
        # mt_gym.portable's products and tanh: BLAS and numpy's tanh round by the CPU
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = portable.tanh(portable.matmul(h, w) + b)
        return (portable.matmul(h, self.weights[-1]) + self.biases[-1])[..., 0]

    def signed_excitation(self, observations: ArrayLike) -> NDArray[np.float64]:
        """``w`` in [-1, 1] for a batch of observations (n, 6)."""
        h = self._normalised(observations)
        linear = 0.0 if self.skip is None else portable.dot(h, self.skip)
        return np.clip(self._network(h) + linear, -1.0, 1.0)

    def centred(self) -> MLPPolicy:
        """This policy with its output bias moved so that ``f = 0`` at the target at rest
        (observation 0), to round-off: there ``w = 0`` whatever the weights, so the target stays
        an equilibrium of the closed loop, as it is of the state feedback ``s``."""
        biases = [b.copy() for b in self.biases]
        biases[-1] = biases[-1] - self._network(self._normalised(np.zeros((1, 6))))
        return type(self)(self.weights, biases, self.obs_mean, self.obs_var, self.control_dt,
                          self.skip)

    def check_control_period(self, control_dt: float) -> None:
        """Warn when run at another period than the one it was trained at."""
        warn_unless_period(f"this policy was trained at {self.control_dt} s", self.control_dt,
                           control_dt)

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(u1, u2)`` of :meth:`signed_excitation` for a batch of observations (n, 6)."""
        return split_signed(self.signed_excitation(observations))
