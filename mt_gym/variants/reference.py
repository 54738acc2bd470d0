r"""Time-varying targets ``xd(t) = xd + r(t)`` for the tracking variant.

The error state keeps the paper's definition ``x̃1 = xd(t) - x1``. Since ``x1`` enters eq. (14)
only through ``x2 = ẋ1``, a moving target changes nothing in the plant; over one control period

.. math:: \tilde x_1(t_{k+1}) = \Phi_h(x(t_k), u)_1 + r(t_{k+1}) - r(t_k)

exactly, for any reference ``r``: the exact step plus the reference's increment.

Every reference is one of three specifications, each of which draws a concrete
:class:`ReferenceSignal` per episode (the random one from uniform numbers of the env's
``np_random``, :meth:`Reference.signals`):

==========================  ==================================================================
:class:`StepReference`      ``r(t) = A`` for ``t >= t_s``, 0 before
:class:`SineReference`      ``r(t) = A sin(2π f t + φ)``
:class:`RandomReference`    smooth random: a sum of ``K`` sinusoids with random frequencies in
                            ``[f_min, f_max]``, phases and amplitude shares, ``|r| <= A``
==========================  ==================================================================

All of them are a :class:`ReferenceSignal`: a step plus a sum of sinusoids, evaluated on arrays
so that a vector env holds one signal per sub-env.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from ..checks import (
    require_finite,
    require_int,
    require_non_negative,
    require_number,
    require_positive,
)

__all__ = ["Reference", "StepReference", "SineReference", "RandomReference", "ReferenceSignal",
           "WAVE_FIELDS", "as_reference"]


@dataclass(frozen=True)
class ReferenceSignal:
    r"""``r(t) = s H(t - t_s) + Σ_k A_k sin(2π f_k t + φ_k)`` [m], for one or many sub-envs.

    Parameters
    ----------
    step_size, step_time : ndarray, shape (n,)
        ``s`` [m] and ``t_s`` [s].
    amplitudes, frequencies, phases : ndarray, shape (n, K)
        ``A_k`` [m], ``f_k`` [Hz], ``φ_k`` [rad].
    """

    step_size: NDArray[np.float64]
    step_time: NDArray[np.float64]
    amplitudes: NDArray[np.float64]
    frequencies: NDArray[np.float64]
    phases: NDArray[np.float64]

    @classmethod
    def single(cls, step_size: float = 0.0, step_time: float = 0.0,
               amplitudes: ArrayLike = (), frequencies: ArrayLike = (),
               phases: ArrayLike = ()) -> ReferenceSignal:
        """One signal (``n = 1``)."""
        return cls(np.array([step_size], float), np.array([step_time], float),
                   np.atleast_1d(np.asarray(amplitudes, float))[None],
                   np.atleast_1d(np.asarray(frequencies, float))[None],
                   np.atleast_1d(np.asarray(phases, float))[None])

    @classmethod
    def stack(cls, signals: Sequence[ReferenceSignal]) -> ReferenceSignal:
        """The signals one after the other (``n`` the sum of theirs)."""
        return cls(*(np.concatenate([getattr(s, f) for s in signals]) for f in _FIELDS))

    def offset(self, t: ArrayLike) -> NDArray[np.float64]:
        """``r(t)`` [m] of every signal at its own time ``t`` (shape (n,))."""
        return self.offset_and_rate(t)[0]

    def rate(self, t: ArrayLike) -> NDArray[np.float64]:
        """``ṙ(t)`` [m/s], the step's jump excluded."""
        return self.offset_and_rate(t)[1]

    def offset_and_rate(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(r(t), ṙ(t))``, the angles computed once, with :func:`mt_gym.portable.sin` and
        ``cos`` (the same bits on any CPU). The envs' compiled module evaluates the same
        operations in the same order in one pass (:func:`mt_gym.envs.compiled.offset_and_rate`)."""
        t = np.asarray(t, float)
        angle = self._angle(t)
        waves = self.amplitudes * portable.sin(angle)
        offset = np.where(t >= self.step_time, self.step_size, 0.0) + _sum(waves)
        return offset, self._rate(angle)

    def _rate(self, angle: NDArray[np.float64]) -> NDArray[np.float64]:
        return _sum((2 * np.pi) * self.frequencies * self.amplitudes * portable.cos(angle))

    def _angle(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return (2 * np.pi) * self.frequencies * t[..., None] + self.phases

    def take(self, index: ArrayLike) -> ReferenceSignal:
        """The signals of sub-envs ``index``."""
        return ReferenceSignal(*(getattr(self, f)[index] for f in _FIELDS))

    def put(self, index: ArrayLike, other: ReferenceSignal) -> None:
        """Overwrite the signals of sub-envs ``index`` with ``other`` (a sub-env reset)."""
        for f in _FIELDS:
            getattr(self, f)[index] = getattr(other, f)


_FIELDS = ("step_size", "step_time", "amplitudes", "frequencies", "phases")
#: The arrays in the order of the envs' compiled ``reference_values``.
WAVE_FIELDS = ("amplitudes", "frequencies", "phases", "step_size", "step_time")


def _sum(waves: NDArray[np.float64]) -> NDArray[np.float64]:
    """``waves.sum(axis=-1)``, the same numbers: below 8 terms numpy adds them one after the
    other, as this does column by column, which is much faster over a short last axis."""
    k = waves.shape[-1]
    if k == 0 or k >= 8:
        return waves.sum(axis=-1)
    total = waves[..., 0].copy()
    for j in range(1, k):
        total += waves[..., j]
    return total


class Reference:
    """A specification that draws one :class:`ReferenceSignal` per episode."""

    #: Number of sinusoids of every drawn signal (so that signals of sub-envs stack).
    components: int = 0

    @property
    def max_offset(self) -> float:
        """Largest ``|r(t)|`` [m] any drawn signal reaches."""
        raise NotImplementedError

    #: How many uniform numbers in [0, 1) one episode's signal takes.
    draws: int = 0

    def sample(self, rng: np.random.Generator) -> ReferenceSignal:
        """One signal for one episode, from :attr:`draws` numbers of one ``rng.random`` call."""
        return self.signals(rng.random((1, self.draws)))

    def signals(self, uniforms: NDArray[np.float64]) -> ReferenceSignal:
        """The signals of ``k`` episodes from uniform numbers in [0, 1), shape
        (k, :attr:`draws`) (the envs draw them in blocks)."""
        raise NotImplementedError


def _check(name: str, value: float, *, positive: bool = False) -> float:
    return require_positive(name, value) if positive else require_finite(name, value)


@dataclass(frozen=True)
class StepReference(Reference):
    """``r(t) = amplitude`` for ``t >= time``, 0 before: a set-point change.

    Parameters
    ----------
    amplitude : float
        Size of the step [m] (either sign).
    time : float
        Instant of the step [s], ``>= 0``.
    """

    amplitude: float = 0.03
    time: float = 1.0
    #: Name of the specification in mappings (and in ``dataclasses.asdict``, so that an env
    #: spec's JSON form makes the same reference again).
    kind: str = field(default="step", init=False, repr=False)

    def __post_init__(self) -> None:
        _check("StepReference.amplitude", self.amplitude)
        require_non_negative("StepReference.time", self.time)

    @property
    def max_offset(self) -> float:
        return abs(self.amplitude)

    def signals(self, uniforms: NDArray[np.float64]) -> ReferenceSignal:
        k = uniforms.shape[0]
        return ReferenceSignal(np.full(k, float(self.amplitude)), np.full(k, float(self.time)),
                               *np.zeros((3, k, 0)))


@dataclass(frozen=True)
class SineReference(Reference):
    """``r(t) = amplitude sin(2π frequency t + phase)``.

    Parameters
    ----------
    amplitude : float
        [m], positive.
    frequency : float
        [Hz], positive.
    phase : float
        [rad].

    Examples
    --------
    >>> s = SineReference(amplitude=0.02, frequency=0.25).sample(np.random.default_rng(0))
    >>> [round(float(v), 6) for v in (s.offset([1.0])[0], s.rate([0.0])[0])]
    [0.02, 0.031416]
    """

    amplitude: float = 0.03
    frequency: float = 0.2
    phase: float = 0.0
    kind: str = field(default="sine", init=False, repr=False)
    components = 1

    def __post_init__(self) -> None:
        _check("SineReference.amplitude", self.amplitude, positive=True)
        _check("SineReference.frequency", self.frequency, positive=True)
        _check("SineReference.phase", self.phase)

    @property
    def max_offset(self) -> float:
        return self.amplitude

    def signals(self, uniforms: NDArray[np.float64]) -> ReferenceSignal:
        k = uniforms.shape[0]
        return ReferenceSignal(np.zeros(k), np.zeros(k), np.full((k, 1), float(self.amplitude)),
                               np.full((k, 1), float(self.frequency)),
                               np.full((k, 1), float(self.phase)))


@dataclass(frozen=True)
class RandomReference(Reference):
    """A smooth random reference, drawn per episode from the env's ``np_random``.

    ``r(t) = Σ_k A w_k sin(2π f_k t + φ_k)`` with ``f_k ~ U(min_frequency, max_frequency)``,
    ``φ_k ~ U(0, 2π)`` and shares ``w ~ Dirichlet(1, ..., 1)`` (so ``|r| <= A``), from
    ``3K - 1`` uniform numbers ``U`` in [0, 1), in that order: ``f_k = f_min + (f_max - f_min)
    U`` and ``φ_k = 2π U`` (``Generator.uniform``'s formula), and the shares as the spacings
    of ``K - 1`` sorted numbers (the gaps between 0, the sorted ``U`` and 1: uniform spacings
    are Dirichlet(1, ..., 1) distributed), so that every episode takes the same count. With
    ``rest_fraction`` positive, one more uniform ``s`` comes last, and an episode with
    ``s < rest_fraction`` keeps its target at rest (``r ≡ 0``: the regulation task, with the
    reference's entries observed as zeros).

    Parameters
    ----------
    amplitude : float
        ``A`` [m], positive.
    min_frequency, max_frequency : float
        Frequency range [Hz], ``0 < min <= max``.
    components : int
        ``K``, at least 1.
    rest_fraction : float
        Share of the episodes whose target stays at rest, in ``[0, 1)``; 0 (the default)
        draws nothing for it.
    """

    amplitude: float = 0.04
    min_frequency: float = 0.1
    max_frequency: float = 0.5
    components: int = 3
    rest_fraction: float = 0.0
    kind: str = field(default="random", init=False, repr=False)

    def __post_init__(self) -> None:
        _check("RandomReference.amplitude", self.amplitude, positive=True)
        lo = _check("RandomReference.min_frequency", self.min_frequency, positive=True)
        hi = _check("RandomReference.max_frequency", self.max_frequency, positive=True)
        if lo > hi:
            raise ValueError(f"RandomReference.min_frequency={lo!r} exceeds max_frequency={hi!r}")
        require_int("RandomReference.components", self.components, 1)
        require_number("RandomReference.rest_fraction", self.rest_fraction, 0, 1, high_open=True)

    @property
    def max_offset(self) -> float:
        return self.amplitude

    @property
    def draws(self) -> int:  # type: ignore[override]
        return 3 * self.components - 1 + (self.rest_fraction > 0)

    def signals(self, uniforms: NDArray[np.float64]) -> ReferenceSignal:
        k, n = self.components, uniforms.shape[0]
        lo, hi = self.min_frequency, self.max_frequency
        frequencies = lo + (hi - lo) * uniforms[:, :k]
        phases = (2 * np.pi) * uniforms[:, k:2 * k]
        cuts = np.sort(uniforms[:, 2 * k:3 * k - 1], axis=1)
        bounds = np.concatenate((np.zeros((n, 1)), cuts, np.ones((n, 1))), axis=1)
        shares = np.diff(bounds, axis=1)
        amplitude = np.full((n, 1), self.amplitude)
        if self.rest_fraction > 0:
            amplitude[uniforms[:, 3 * k - 1] < self.rest_fraction] = 0.0
        return ReferenceSignal(np.zeros(n), np.zeros(n), amplitude * shares, frequencies,
                               phases)


_KINDS: dict[str, type[Reference]] = {
    "step": StepReference, "sine": SineReference, "random": RandomReference}


def as_reference(value: Reference | Mapping[str, Any] | None) -> Reference | None:
    """``value`` as a :class:`Reference`: an instance, ``None``, or a mapping such as
    ``{"kind": "sine", "amplitude": 0.02, "frequency": 0.2}`` (the form YAML files use, and
    ``dataclasses.asdict`` gives)."""
    if value is None or isinstance(value, Reference):
        return value
    if isinstance(value, Mapping):
        fields = dict(value)
        kind = fields.pop("kind", None)
        if kind not in _KINDS:
            raise ValueError(f"reference kind must be one of {sorted(_KINDS)}, got {kind!r}")
        try:
            return _KINDS[kind](**fields)
        except TypeError as exc:
            raise ValueError(f"reference: {exc}") from None
    raise ValueError(f"reference must be a Reference, a mapping or None, got {value!r}")
