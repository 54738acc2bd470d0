"""Optimal solutions for many initial states, cached on disk so that nothing is solved twice.

Each result is one ``.npz`` file named by the SHA-256 of its key: the initial state (exact
float hex) and :meth:`OptimalControlProblem.cache_identity` (plant, control period, horizon,
cost, limits, solver options, warm start), and it stores that key, its format and a checksum
(:mod:`mt_gym.optimal.result`). A file is written to a temporary name in the cache folder and
moved into place with ``os.replace``, so an interrupted batch leaves only complete entries, and
running it again resumes where it stopped. An entry that cannot be read, fails its checksum or
holds another key is reported (a warning naming the file), solved again and replaced; the other
entries are unaffected.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..outputs import atomic_path
from .multistart import MultiStart, solve_multistart
from .problem import OptimalControlProblem
from .result import OptimalResult

__all__ = ["cache_key", "load_cached", "solve_batch"]

#: Bumped whenever the transcription changes what a key's solve returns.
CACHE_VERSION = "1"


def cache_key(problem: OptimalControlProblem, x0: ArrayLike,
              multistart: MultiStart | None = None) -> str:
    """The JSON text that identifies one solve (its SHA-256 names the cache file); a
    multi-start solve adds its :class:`MultiStart` (single solves keep their keys)."""
    state = [float(v).hex() for v in np.asarray(x0, dtype=np.float64).ravel()]
    ident = {"version": CACHE_VERSION, "state": state, **problem.cache_identity()}
    if multistart is not None:
        ident["multistart"] = repr(multistart)
    return json.dumps(ident, sort_keys=True)


def _path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"{hashlib.sha256(key.encode()).hexdigest()}.npz"


def _load(path: Path, key: str, then: str = "solving it again and replacing it",
          ) -> OptimalResult | None:
    """The cached result of ``key``, or ``None`` (absent, or damaged: reported, saying what
    happens ``then``)."""
    if not path.exists():
        return None
    try:
        result, stored = OptimalResult.load(path)
    except Exception as exc:  # noqa: BLE001 - a bad zip raises many types; any is a bad entry
        warnings.warn(f"optimal cache: {path} is damaged ({type(exc).__name__}: {exc}); {then}",
                      stacklevel=3)
        return None
    if stored != key:
        warnings.warn(f"optimal cache: {path} holds another key; {then}", stacklevel=3)
        return None
    return result


def load_cached(
    initial_states: Iterable[ArrayLike],
    problem: OptimalControlProblem | None = None,
    *,
    cache_dir: str | Path,
    multistart: MultiStart | None = None,
) -> list[OptimalResult | None]:
    """The cached solutions of :func:`solve_batch` for each initial state, solving and
    writing nothing: ``None`` where the cache has no valid entry (a damaged one is reported).

    For a reader that must not modify the cache (``mt-gym demo`` reads the committed
    ``results/benchmark/optimal_cache``) or cannot wait for IPOPT. The arguments are those of
    :func:`solve_batch`; an entry is found only for the same problem, state and multi-start.
    """
    problem = OptimalControlProblem() if problem is None else problem
    folder = Path(cache_dir)
    out = []
    for x0 in initial_states:
        key = cache_key(problem, np.asarray(x0, dtype=np.float64), multistart)
        out.append(_load(_path(folder, key), key, then="treated as not cached"))
    return out


def _store(path: Path, key: str, result: OptimalResult) -> None:
    atomic_path(path, lambda tmp: result.save(tmp, key))


def solve_batch(
    initial_states: Iterable[ArrayLike],
    problem: OptimalControlProblem | None = None,
    *,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    multistart: MultiStart | None = None,
) -> list[OptimalResult]:
    """Solve the optimal-control problem from each initial state, reusing cached solutions.

    Parameters
    ----------
    initial_states : iterable of array_like, each shape (6,)
        Physical start states.
    problem : OptimalControlProblem, optional
        Defaults to the benchmark's (default plant, 10 ms, :class:`~mt_gym.cost.BenchmarkCost`).
    cache_dir : str or Path, optional
        Folder of the cache; ``None`` disables it.
    progress : bool
        Show a tqdm progress bar.
    retry_failed : bool
        Solve again states whose cached result is a failure.
    multistart : MultiStart, optional
        Solve each state from several initial guesses (:func:`solve_multistart`) and keep the
        best; each result then records every guess's cost in ``start_costs``. ``None``: one
        solve warm-started from the switched LQR.

    Returns
    -------
    list of OptimalResult
        In the order of ``initial_states``; failed solves are included with ``success=False``.
    """
    problem = OptimalControlProblem() if problem is None else problem
    states = [np.asarray(x, dtype=np.float64) for x in initial_states]
    folder = None if cache_dir is None else Path(cache_dir)
    iterator: Iterable[np.ndarray] = states
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(states, desc="optimal control", unit="state")
        iterator = bar
    results = []
    solved = cached = 0
    for x0 in iterator:
        key = cache_key(problem, x0, multistart)
        result = None if folder is None else _load(_path(folder, key), key)
        if result is not None and (result.success or not retry_failed):
            cached += 1
        else:
            result = (problem.solve(x0) if multistart is None
                      else solve_multistart(problem, x0, multistart))
            solved += 1
            if folder is not None:
                _store(_path(folder, key), key, result)
        results.append(result)
        if bar is not None:
            bar.set_postfix(solved=solved, cached=cached, failed=sum(not r.success for r in results))
    return results
