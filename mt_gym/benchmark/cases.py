r"""Fixed sets of initial states: the training validation set and the held-out benchmark.

Both are deterministic functions of a seed, documented here, and disjoint
(``tests/test_benchmark.py`` checks it). States are physical (SI), in the paper's order
``(x̃1 [m], x2 [m/s], F1T [N], F2T [N], a1, a2)``.

Benchmark (:func:`benchmark_cases`, 60 cases by default)
    * ``paper``: the paper's ``x̃1(0) = 0.05 m`` at rest;
    * ``rest±e``: at rest with ``e`` in ±(2, 5, 10, 20, 35, 50, 75, 100, 120, 130) mm
      except +50 mm (the paper's case), plus +0.8 mm inside the band: 20 cases from the
      1 mm band to near the 135.15 mm termination bound;
    * ``random-k``: the rest drawn from ``numpy.random.default_rng(seed)``: ``x̃1 ~ U(-0.12,
      0.12) m``, ``x2 ~ U(-0.3, 0.3) m/s``, ``a1, a2 ~ U(0, 0.3)`` and tendon forces near their
      isometric steady state, ``F_p = F0M a_p (1 + U(-0.2, 0.2))`` (eq. 6 with ``x2 = 0``:
      ``F = g a / b = F0M a``).

Validation (:func:`validation_states`, 12 states by default)
    Drawn the same way from a different seed (``x̃1 ~ U(-0.1, 0.1)`` m, ``x2 ~ U(-0.2, 0.2)``,
    activations in ``U(0, 0.2)``), plus rest starts at ±30 mm and ±80 mm, which no benchmark
    case uses; with ``far=True`` (for a family trained on starts out to 13 cm, validated on
    the randomised plant), also at ±(105, 115, 127.5) mm, which no other set uses.

Selection (:func:`selection_cases`, 64 cases by default)
    For choosing among pilot runs (hyperparameters, families) without looking at the held-out
    cases: rest starts at ±(3.5, 7.5, 15, 45, 90, 110, 125) mm, which neither other set uses, and random
    states drawn as the benchmark's ``random-k`` (the same ranges) from another seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..checks import require_non_negative_int
from ..plant import PlantParams
from ..task import TerminationLimits, validate_state

__all__ = ["BENCHMARK_SEED", "BenchmarkCase", "FAR_VALIDATION_ERRORS", "PAPER_ERROR", "RestStarts",
           "benchmark_cases", "first_cases", "random_states", "selection_cases",
           "validation_states"]

#: The paper's start error ``x̃1(0)`` [m] (Section 4).
PAPER_ERROR = 0.05
#: Seed of the held-out benchmark cases (:func:`benchmark_cases`).
BENCHMARK_SEED = 20260
VALIDATION_SEED = 777
SELECTION_SEED = 778
_REST_ERRORS_MM = (2, 5, 10, 20, 35, 50, 75, 100, 120, 130)


@dataclass(frozen=True)
class BenchmarkCase:
    """One initial state of the benchmark.

    Attributes
    ----------
    name : str
        ``paper``, ``rest+0.0200`` or ``random-07``.
    state : ndarray, shape (6,)
        Physical initial state.
    """

    name: str
    state: NDArray[np.float64]


def random_states(rng: np.random.Generator, n: int, error: float, speed: float,
                  activation: float, params: PlantParams) -> list[NDArray[np.float64]]:
    """``n`` moving states drawn as the module docstring's ``random-k`` cases, with ranges
    ``x̃1 ~ U(-error, error)`` [m], ``x2 ~ U(-speed, speed)`` [m/s], ``a_p ~ U(0, activation)``
    and tendon forces near their isometric steady state (also the training's moving starts,
    :class:`mt_gym.rl.wrappers.MovingStarts`, from other generators)."""
    f0 = np.array([params.muscle1.max_isometric_force, params.muscle2.max_isometric_force])
    out = []
    for _ in range(n):
        a = rng.uniform(0.0, activation, 2)
        x = np.array([rng.uniform(-error, error), rng.uniform(-speed, speed),
                      *(f0 * a * (1.0 + rng.uniform(-0.2, 0.2, 2))), *a])
        out.append(validate_state(x, params, TerminationLimits()))
    return out


def benchmark_cases(n_random: int = 39, seed: int = BENCHMARK_SEED,
                    params: PlantParams | None = None) -> list[BenchmarkCase]:
    """The held-out benchmark set of the module docstring: 1 + 20 + ``n_random`` cases.

    Raises
    ------
    ValueError
        If ``n_random`` is negative.
    """
    require_non_negative_int("n_random", n_random)
    params = PlantParams() if params is None else params
    cases = [BenchmarkCase("paper", np.array([PAPER_ERROR, 0, 0, 0, 0, 0], dtype=float))]
    for mm in _REST_ERRORS_MM:
        for sign in (1, -1):
            e = sign * mm * 1e-3
            if np.isclose(e, PAPER_ERROR):
                continue
            cases.append(BenchmarkCase(f"rest{e:+.4f}", np.array([e, 0, 0, 0, 0, 0], float)))
    # +50 mm is the paper's case; the 20th rest case starts inside the band
    cases.append(BenchmarkCase("rest+0.0008", np.array([8e-4, 0, 0, 0, 0, 0], float)))
    rng = np.random.default_rng(seed)
    for k, x in enumerate(random_states(rng, n_random, 0.12, 0.3, 0.3, params)):
        cases.append(BenchmarkCase(f"random-{k:02d}", x))
    return cases


def first_cases(n_random: int = 39, seed: int = BENCHMARK_SEED, max_cases: int = 0,
                ) -> list[BenchmarkCase]:
    """The first ``max_cases`` of :func:`benchmark_cases` (all of them for 0): a benchmark's
    quick mode scores a prefix of the full case list."""
    cases = benchmark_cases(n_random, seed)
    return cases[:max_cases] if max_cases else cases


@dataclass
class RestStarts:
    """The rest starts of the controller studies (``baselines/tune_lqr.py``,
    ``baselines/optimal_bound.py``): the midpoints of ``n_starts`` equal cells of
    ``[-start_range, start_range]`` and the paper's case, scored by the benchmark cost with
    ``ρ = effort_cost`` over ``horizon`` at ``control_dt``. Each field is a flag of those
    scripts."""

    control_dt: float = 0.01
    """control period of the design and of the simulation [s]"""
    horizon: float = 3.0
    """benchmark horizon [s]"""
    effort_cost: float = 0.01
    """``ρ`` of the benchmark cost"""
    start_range: float = 0.1
    """half-width of the benchmark's start errors [m] (the env's ``reset_error``)"""
    n_starts: int = 20
    """number of benchmark start errors"""
    paper_error: float = PAPER_ERROR
    """the paper's initial error [m] (Sec. III-F)"""

    def rest_errors(self) -> NDArray[np.float64]:
        """The ``n_starts`` start errors [m], cell midpoints (the paper's case not included).

        >>> RestStarts(start_range=0.1, n_starts=4).rest_errors().round(3).tolist()
        [-0.075, -0.025, 0.025, 0.075]
        """
        cells = (np.arange(self.n_starts) + 0.5) / self.n_starts
        return self.start_range * (2.0 * cells - 1.0)


#: The far rest starts of the validation set, ``far=True`` [m] (each at + and -).
FAR_VALIDATION_ERRORS = (0.105, 0.115, 0.1275)


def validation_states(n_random: int = 8, seed: int = VALIDATION_SEED,
                      params: PlantParams | None = None, far: bool = False,
                      ) -> NDArray[np.float64]:
    """The training validation set of the module docstring, shape (4 + ``n_random``, 6), or
    (10 + ``n_random``, 6) with the far rest starts (``far``) after the others."""
    require_non_negative_int("n_random", n_random)
    params = PlantParams() if params is None else params
    errors = (0.03, 0.08) + (FAR_VALIDATION_ERRORS if far else ())
    rest = [np.array([s * e, 0, 0, 0, 0, 0], float) for e in errors for s in (1, -1)]
    rng = np.random.default_rng(seed)
    return np.array(rest + random_states(rng, n_random, 0.1, 0.2, 0.2, params))


def selection_cases(n_random: int = 50, seed: int = SELECTION_SEED,
                    params: PlantParams | None = None) -> list[BenchmarkCase]:
    """The selection set of the module docstring: 14 rest starts and ``n_random`` random
    states, named ``sel-rest+0.0150`` and ``sel-random-07``."""
    require_non_negative_int("n_random", n_random)
    params = PlantParams() if params is None else params
    cases = [BenchmarkCase(f"sel-rest{e:+.4f}", np.array([e, 0, 0, 0, 0, 0], float))
             for mm in (3.5, 7.5, 15, 45, 90, 110, 125) for e in (mm * 1e-3, -mm * 1e-3)]
    rng = np.random.default_rng(seed)
    for k, x in enumerate(random_states(rng, n_random, 0.12, 0.3, 0.3, params)):
        cases.append(BenchmarkCase(f"sel-random-{k:02d}", x))
    return cases
