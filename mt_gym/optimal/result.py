"""What an optimal-control solve returns, its on-disk form, and a policy that replays it.

On disk (``.npz``, :meth:`OptimalResult.save`) a result carries its cache key, the file format
(:data:`FILE_FORMAT`) and a SHA-256 of its arrays and metadata, verified on load; files of
format 1 (no checksum, written before it existed) are still read, checked by the CRC-32 that
the ``.npz`` (a zip) stores per array.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..controllers.base import Policy

__all__ = ["OptimalResult", "SequencePolicy"]

#: Version of the ``.npz`` layout: 2 adds ``format`` and ``checksum`` to the metadata.
FILE_FORMAT = 2


def _checksum(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str:
    """SHA-256 of the arrays (name, dtype, shape, bytes) and the metadata but the checksum."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(json.dumps({k: v for k, v in meta.items() if k != "checksum"},
                        sort_keys=True).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class OptimalResult:
    """One solve of the optimal-control problem from one initial state.

    ``states`` is the multiple-shooting trajectory, each interval of which was re-checked with
    the numpy :class:`mt_gym.plant.ExactStep` (``max_defect``), and ``cost`` is
    :meth:`mt_gym.cost.BenchmarkCost.evaluate` of it. Replaying :attr:`excitations` open loop
    reproduces it only over short horizons: the plant is unstable (+19.2 1/s), so open loop
    any round-off grows like ``exp(19.2 t)``; realising ``J*`` over the full horizon needs
    feedback (:class:`mt_gym.optimal.NMPCPolicy`). A failed solve keeps its last iterate for
    diagnosis but has ``cost = None``.

    Attributes
    ----------
    initial_state : ndarray, shape (6,)
        Physical start state (SI).
    excitations : ndarray, shape (N, 2)
        Piecewise-constant ``(u1, u2)`` in [0, 1], one row per control period.
    states : ndarray, shape (N + 1, 6)
        Physical states at the sample instants (the solver's, checked interval by interval).
    control_dt : float
        Control period [s].
    cost : float or None
        Benchmark cost ``J`` [s] of :attr:`excitations` and :attr:`states`
        (:class:`mt_gym.cost.BenchmarkCost`); ``None`` unless :attr:`success`.
    success : bool
        IPOPT converged, every shooting interval re-checks with the numpy step, and no state
        is terminal.
    status : str
        IPOPT's ``return_status`` (e.g. ``"Solve_Succeeded"``), followed by the reason a check
        failed, if one did.
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall time of the solve [s].
    objective : float
        IPOPT's final objective (equals ``cost`` to solver tolerance on success).
    max_defect : float
        Largest shooting defect ``|Φ_h(x_k, u_k) - x_{k+1}|`` by the numpy step, divided by the
        observation scale [-].
    start_costs : dict or None
        For a multi-start solve (:func:`mt_gym.optimal.solve_multistart`), the cost each
        initial guess reached (``None`` where it failed); ``None`` for a single solve.
    """

    initial_state: NDArray[np.float64]
    excitations: NDArray[np.float64]
    states: NDArray[np.float64]
    control_dt: float
    cost: float | None
    success: bool
    status: str
    iterations: int
    solve_time: float
    objective: float
    max_defect: float
    start_costs: dict[str, float | None] | None = None

    @property
    def times(self) -> NDArray[np.float64]:
        """Sample instants [s], shape (N + 1,)."""
        return self.control_dt * np.arange(len(self.states), dtype=np.float64)

    @property
    def horizon_steps(self) -> int:
        return len(self.excitations)

    def policy(self) -> SequencePolicy:
        """A policy that replays :attr:`excitations` through ``predict()``."""
        return SequencePolicy(self.excitations)

    def save(self, path: str | Path, key: str = "") -> None:
        """Write to ``path`` (``.npz``), non-atomically; :func:`mt_gym.optimal.solve_batch`
        wraps it in an atomic replace."""
        meta: dict[str, Any] = {
            "control_dt": self.control_dt,
            "cost": self.cost,
            "success": self.success,
            "status": self.status,
            "iterations": self.iterations,
            "solve_time": self.solve_time,
            "objective": self.objective,
            "max_defect": self.max_defect,
            "key": key,
            "format": FILE_FORMAT,
        }
        if self.start_costs is not None:
            meta["start_costs"] = self.start_costs
        arrays = {"initial_state": np.asarray(self.initial_state),
                  "excitations": np.asarray(self.excitations), "states": np.asarray(self.states)}
        meta["checksum"] = _checksum(arrays, meta)
        with open(path, "wb") as f:
            # numpy's stub: mypy matches **arrays against allow_pickle: bool as well
            np.savez(f, **arrays, meta=np.array(json.dumps(meta)))  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> tuple[OptimalResult, str]:
        """The result stored at ``path`` and the cache key it was saved with.

        Raises
        ------
        ValueError
            If the checksum does not match or the format is unknown (a truncated or
            damaged zip raises ``zipfile.BadZipFile``, ``EOFError`` or ``OSError``).
        """
        with np.load(path, allow_pickle=False) as data:
            meta: dict[str, Any] = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in ("initial_state", "excitations", "states")}
        fmt = meta.pop("format", 1)
        if fmt != 1:
            if fmt != FILE_FORMAT:
                raise ValueError(f"{path}: file format {fmt!r}, this version reads "
                                 f"{FILE_FORMAT}")
            if meta.get("checksum") != _checksum(arrays, {**meta, "format": fmt}):
                raise ValueError(f"{path}: checksum mismatch (damaged content)")
        meta.pop("checksum", None)
        key = meta.pop("key")
        return cls(**arrays, **meta), key


class SequencePolicy(Policy):
    """Open-loop replay of an excitation sequence behind ``predict()``.

    Each call returns the next row whatever the observation, so that an optimal sequence can be
    scored by :func:`mt_gym.evaluation.rollout` like any policy; ``episode_start`` true (or
    :meth:`reset`) rewinds it.

    Parameters
    ----------
    excitations : array_like, shape (N, 2)
        In [0, 1].

    Raises
    ------
    ValueError
        If the sequence is not (N, 2), finite and in [0, 1].
    """

    def __init__(self, excitations: ArrayLike) -> None:
        u = np.array(excitations, dtype=np.float64)
        if u.ndim != 2 or u.shape[1] != 2 or not np.all(np.isfinite(u)):
            raise ValueError(f"excitations must be a finite (N, 2) array, got shape {u.shape}")
        if np.any(u < 0.0) or np.any(u > 1.0):
            raise ValueError("excitations must lie in [0, 1]")
        self.excitations = u
        self._k = 0

    action_dtype = np.float64  # the sequence as given, so that the replay is exact

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Rewind to the first excitation."""
        self._k = 0

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """The next excitation (1, 2), whatever the one observation (1, k)."""
        if len(observations) != 1:
            raise ValueError("SequencePolicy replays one episode: pass a single observation")
        if self._k >= len(self.excitations):
            raise RuntimeError(
                f"the sequence has {len(self.excitations)} steps and is exhausted; call reset()"
            )
        u = self.excitations[self._k : self._k + 1].copy()
        self._k += 1
        return u
