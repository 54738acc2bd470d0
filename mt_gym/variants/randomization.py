"""Per-episode plant parameters: domain randomisation and fixed plant mismatches.

The env keeps a *nominal* :class:`~mt_gym.plant.PlantParams` (the model a controller is
designed on, and the one that scales observations); a :class:`ParameterRandomization` turns it
into the plant of each episode by multiplying chosen parameters by factors drawn from
``np_random``. A distribution may be :class:`Fixed`, which gives a deterministic mismatch (the
robustness benchmark's "mass x 2" is ``ParameterRandomization(mass=Fixed(2.0))``).

Geometry stays nominal: ``L`` and ``xd`` are those of the nominal plant, since they describe
the task, not the muscles.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import portable
from ..checks import require_positive, require_positive_fields
from ..plant import MusculotendonParams, PlantParams
from ..plant.params import plant_columns

__all__ = ["Fixed", "Uniform", "LogUniform", "ParameterRandomization", "FACTORS",
           "as_randomization", "parameter_values"]


@dataclass(frozen=True)
class Fixed:
    """The factor ``value``, every episode (draws nothing)."""

    value: float
    #: Name of the distribution in mappings (and in ``dataclasses.asdict``, so that an env
    #: spec's JSON form makes the same distribution again).
    kind: str = field(default="fixed", init=False, repr=False)

    def __post_init__(self) -> None:
        require_positive("Fixed.value", self.value)

    @property
    def bounds(self) -> tuple[float, float]:
        return (float(self.value), float(self.value))

    def sample(self, rng: np.random.Generator) -> float:
        return float(self.value)


@dataclass(frozen=True)
class Uniform:
    """A factor ``~ U(low, high)``, ``0 < low <= high``."""

    low: float
    high: float
    kind: str = field(default="uniform", init=False, repr=False)

    def __post_init__(self) -> None:
        name = type(self).__name__
        require_positive_fields(self, ("low", "high"))
        if self.low > self.high:
            raise ValueError(f"{name}.low={self.low!r} exceeds high={self.high!r}")

    @property
    def bounds(self) -> tuple[float, float]:
        return (float(self.low), float(self.high))

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class LogUniform(Uniform):
    """A factor whose logarithm is ``~ U(log low, log high)``: as likely halved as doubled."""

    kind: str = field(default="loguniform", init=False, repr=False)

    def sample(self, rng: np.random.Generator) -> float:
        # mt_gym.portable's log and exp: numpy's own round by the CPU (AVX-512 or not)
        return float(portable.exp(rng.uniform(float(portable.log(self.low)),
                                              float(portable.log(self.high)))))


Distribution = Fixed | Uniform | LogUniform

#: Plant-level and per-muscle fields that can be randomised.
_PLANT_FIELDS = ("mass", "viscosity")
_MUSCLE_FIELDS = ("max_isometric_force", "activation_time", "deactivation_time",
                  "tendon_slack_length")
#: The factors of one episode, in the order of :meth:`ParameterRandomization.draw_factors` and
#: of the keys of :func:`parameter_values`.
FACTORS = (*_PLANT_FIELDS, *(f"muscle{m}.{name}" for m in (1, 2) for name in _MUSCLE_FIELDS))


@dataclass(frozen=True)
class ParameterRandomization:
    """Distributions of the factors that scale the nominal parameters each episode.

    Each field is a distribution of a dimensionless factor (``None``: keep nominal). The
    per-muscle factors are drawn separately for each muscle, unless the field is given for one
    muscle only through ``muscle1_*`` / ``muscle2_*`` (see below). Draw order per episode:
    ``mass, viscosity``, then for muscle 1 and then muscle 2 ``F0M, τact, τdact, LsT`` (fields
    that are ``None`` or ``Fixed`` draw nothing), each from one uniform number of the env's
    ``np_random`` (:meth:`factors_from`).

    The defaults cover the robustness benchmark's conditions (mass x 2, F0M x 0.5, time
    constants x 1.5) with margin.

    Parameters
    ----------
    mass : distribution or None
        Factor on ``M``; default ``LogUniform(0.5, 2.5)``.
    viscosity : distribution or None
        Factor on ``Fv``; default ``LogUniform(0.5, 2.0)``.
    max_isometric_force : distribution or None
        Factor on each ``F0M``; default ``Uniform(0.4, 1.2)``.
    activation_time, deactivation_time : distribution or None
        Factors on each ``τact`` and ``τdact``; default ``Uniform(0.7, 1.7)`` each (with the
        paper's 15/50 ms, ``τact < τdact`` always holds).
    tendon_slack_length : distribution or None
        Factor on each ``LsT``; default ``Uniform(0.95, 1.05)`` (which keeps a 0.13 m start
        error feasible).
    muscles : tuple of int
        Which muscles the per-muscle factors apply to: ``(1, 2)`` (default), ``(1,)`` or
        ``(2,)``; e.g. "F0M x 0.5 in muscle 1 only" is
        ``ParameterRandomization(None, None, Fixed(0.5), None, None, None, muscles=(1,))``.

    Examples
    --------
    >>> r = ParameterRandomization()
    >>> p = r.sample(PlantParams(), np.random.default_rng(0))
    >>> 0.5 * 3.8 <= p.mass <= 2.5 * 3.8, p.target == PlantParams().target
    (True, True)
    """

    mass: Distribution | None = LogUniform(0.5, 2.5)
    viscosity: Distribution | None = LogUniform(0.5, 2.0)
    max_isometric_force: Distribution | None = Uniform(0.4, 1.2)
    activation_time: Distribution | None = Uniform(0.7, 1.7)
    deactivation_time: Distribution | None = Uniform(0.7, 1.7)
    tendon_slack_length: Distribution | None = Uniform(0.95, 1.05)
    muscles: tuple[int, ...] = (1, 2)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "muscles":
                if not value or not set(value) <= {1, 2} or len(set(value)) != len(value):
                    raise ValueError(f"ParameterRandomization.muscles must be (1,), (2,) or "
                                     f"(1, 2), got {value!r}")
            elif value is not None and not isinstance(value, (Fixed, Uniform)):
                raise ValueError(f"ParameterRandomization.{f.name} must be Fixed, Uniform, "
                                 f"LogUniform or None, got {value!r}")

    @classmethod
    def mismatch(cls, muscles: tuple[int, ...] = (1, 2), **factors: float,
                 ) -> ParameterRandomization:
        """A fixed plant mismatch: the given fields scaled by constant factors, the rest
        nominal; e.g. ``mismatch(max_isometric_force=0.5, muscles=(1,))`` halves ``F0M`` of
        muscle 1 in every episode.

        Examples
        --------
        >>> m = ParameterRandomization.mismatch(mass=2.0)
        >>> m.sample(PlantParams(), np.random.default_rng(0)).mass
        7.6
        """
        names = [f.name for f in fields(cls) if f.name != "muscles"]
        unknown = sorted(set(factors) - set(names))
        if unknown:
            raise ValueError(f"ParameterRandomization.mismatch: unknown fields {unknown}; "
                             f"valid: {names}")
        return cls(**{name: Fixed(factors[name]) if name in factors else None for name in names},
                   muscles=muscles)

    def check(self, nominal: PlantParams) -> None:
        """ValueError naming the field if some factor in range gives an invalid plant.

        Only two constraints can fail: ``τact < τdact``, checked at the largest ``τact`` and
        smallest ``τdact``, and the feasibility of the target, which depends on the tendon
        slack lengths alone and is checked at every corner of their ranges
        (:meth:`tendon_corners`).
        """
        for muscle in self.muscles:
            m = _muscle(nominal, muscle)
            t_act = m.activation_time * _end(self.activation_time, 1)
            t_dact = m.deactivation_time * _end(self.deactivation_time, 0)
            if not t_act < t_dact:
                raise ValueError(
                    f"ParameterRandomization.activation_time/deactivation_time: muscle {muscle} "
                    f"can draw tau_act={t_act:g} s >= tau_dact={t_dact:g} s")
        self.tendon_corners(nominal)

    def tendon_corners(self, nominal: PlantParams) -> list[PlantParams]:
        """The plants at every combination of the ends of each randomised muscle's ``LsT``
        range (other factors nominal): the feasible range of ``x̃1``, a concave function of
        the slack lengths, is narrowest at one of them.

        Raises
        ------
        ValueError
            If one of them leaves the target infeasible.
        """
        ends = sorted(set(_end(self.tendon_slack_length, e) for e in (0, 1)))
        corners = []
        for f1 in ends if 1 in self.muscles else [1.0]:
            for f2 in ends if 2 in self.muscles else [1.0]:
                factors = {1: {"tendon_slack_length": f1}, 2: {"tendon_slack_length": f2}}
                try:
                    corners.append(self._apply(nominal, 1.0, 1.0, factors))
                except ValueError as exc:
                    raise ValueError(f"ParameterRandomization.tendon_slack_length: {exc}") from None
        return corners

    def mechanical_corners(self, nominal: PlantParams) -> list[PlantParams]:
        """The plants at every combination of the ends of the ranges that enter the mechanical
        matrix of eq. (14): mass, viscosity and each randomised muscle's ``F0M`` and ``LsT``
        (time constants nominal). The envs build an exact step for each at construction, so
        that a range reaching a plant the step cannot simulate fails there, not mid-training."""
        def ends(dist: Distribution | None) -> list[float]:
            return sorted({_end(dist, 0), _end(dist, 1)})

        corners = []
        per_muscle_ends = [(f, t) for f in ends(self.max_isometric_force)
                           for t in ends(self.tendon_slack_length)]
        for mass in ends(self.mass):
            for viscosity in ends(self.viscosity):
                for f1, t1 in per_muscle_ends if 1 in self.muscles else [(1.0, 1.0)]:
                    for f2, t2 in per_muscle_ends if 2 in self.muscles else [(1.0, 1.0)]:
                        factors = {1: {"max_isometric_force": f1, "tendon_slack_length": t1},
                                   2: {"max_isometric_force": f2, "tendon_slack_length": t2}}
                        corners.append(self._apply(nominal, mass, viscosity, factors))
        return corners

    def error_bound(self, nominal: PlantParams) -> float:
        """The smallest :attr:`~mt_gym.plant.PlantParams.error_bound` [m] of any plant this
        randomisation can draw from ``nominal``."""
        return min(p.error_bound for p in self.tendon_corners(nominal))

    def sample(self, nominal: PlantParams, rng: np.random.Generator) -> PlantParams:
        """The plant of one episode (draw order in the class docstring)."""
        return self.plant(nominal, self.draw_factors(rng))

    def draw_factors(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """The factors of one episode, shape (10,) in the order of :data:`FACTORS` (1 where
        nominal), from :attr:`draws` numbers of one ``Generator.random`` call, in the order of
        the class docstring (:meth:`factors_from`)."""
        return self.factors_from(rng.random((1, self.draws)))[0]

    @property
    def draws(self) -> int:
        """How many uniform numbers in [0, 1) one episode's factors take: one per drawn
        (neither ``Fixed`` nor ``None``) factor."""
        return int(self._layout[1].size)

    def factors_from(self, uniforms: NDArray[np.float64]) -> NDArray[np.float64]:
        """The factors of many episodes, shape (k, 10), from uniform numbers in [0, 1) of
        shape (k, :attr:`draws`), one column per drawn factor in draw order.

        ``Generator.uniform(low, high)`` is ``low + (high - low) * Generator.random()``, and
        this is that formula: each factor is the one ``uniform`` would draw from the same
        number (for ``LogUniform``, of the logarithm)."""
        factors, slots, lows, ranges, logs = self._layout
        factors = np.repeat(factors[None], uniforms.shape[0], axis=0)
        if slots.size:
            draws = lows + ranges * uniforms
            factors[:, slots] = np.where(logs, portable.exp(draws), draws)
        return factors

    @cached_property
    def _layout(self) -> tuple[NDArray[Any], ...]:
        """For :meth:`draw_factors`: the fixed factors (1 where nominal), and the index in
        :data:`FACTORS`, low bound and width (of the logarithm for ``LogUniform``) and kind of
        each factor drawn, in draw order."""
        order = [(0, self.mass), (1, self.viscosity)]
        for muscle in self.muscles:
            order += [(FACTORS.index(f"muscle{muscle}.{name}"), getattr(self, name))
                      for name in _MUSCLE_FIELDS]
        fixed = np.ones(len(FACTORS))
        slots, lows, highs, logs = [], [], [], []
        for slot, dist in order:
            if isinstance(dist, Fixed):
                fixed[slot] = dist.value
            elif dist is not None:
                log = isinstance(dist, LogUniform)
                slots.append(slot)
                lows.append(float(portable.log(dist.low)) if log else dist.low)
                highs.append(float(portable.log(dist.high)) if log else dist.high)
                logs.append(log)
        lows_array = np.array(lows, dtype=np.float64)
        return (fixed, np.array(slots, dtype=np.intp), lows_array,
                np.array(highs, dtype=np.float64) - lows_array, np.array(logs, dtype=bool))

    def plant(self, nominal: PlantParams, factors: NDArray[np.float64]) -> PlantParams:
        """The plant of :meth:`draw_factors`' ``factors`` (a validated :class:`PlantParams`)."""
        f = dict(zip(FACTORS, factors.tolist(), strict=True))
        per_muscle = {m: {name: f[f"muscle{m}.{name}"] for name in _MUSCLE_FIELDS} for m in (1, 2)}
        return self._apply(nominal, f["mass"], f["viscosity"], per_muscle)

    @staticmethod
    def plants(nominal: PlantParams, factors: NDArray[np.float64]) -> PlantParams:
        """The plants of many rows of factors (shape (n, 10)) at once, as the array-valued
        :func:`~mt_gym.plant.params.plant_columns` (each value that of :meth:`plant`, by
        the same product)."""
        f = dict(zip(FACTORS, factors.T, strict=True))
        muscles = {}
        for muscle in (1, 2):
            m = _muscle(nominal, muscle)
            values = {name: getattr(m, name) for name in ("optimal_fiber_length", "time_scale")}
            values.update({name: getattr(m, name) * f[f"muscle{muscle}.{name}"]
                           for name in _MUSCLE_FIELDS})
            muscles[f"muscle{muscle}"] = values
        assert nominal.length is not None and nominal.target is not None  # PlantParams sets them
        return plant_columns(nominal.mass * f["mass"], nominal.viscosity * f["viscosity"],
                             nominal.length, nominal.target, **muscles)

    @staticmethod
    def _apply(nominal: PlantParams, mass: float, viscosity: float,
               per_muscle: dict[int, dict[str, float]]) -> PlantParams:
        muscles = {}
        for muscle in (1, 2):
            m = _muscle(nominal, muscle)
            factors = per_muscle.get(muscle, {})
            muscles[f"muscle{muscle}"] = replace(
                m, **{name: getattr(m, name) * factors.get(name, 1.0) for name in _MUSCLE_FIELDS})
        return PlantParams(mass=nominal.mass * mass, viscosity=nominal.viscosity * viscosity,
                           length=nominal.length, target=nominal.target, **muscles)


def _end(dist: Distribution | None, end: int) -> float:
    """The low (``end = 0``) or high (1) factor of ``dist``; 1 for a nominal field."""
    return 1.0 if dist is None else dist.bounds[end]


def _muscle(params: PlantParams, muscle: int) -> MusculotendonParams:
    return params.muscle1 if muscle == 1 else params.muscle2


def parameter_values(params: PlantParams) -> dict[str, Any]:
    """The randomisable parameters of ``params`` as a flat dict (``info["params"]``):
    ``mass``, ``viscosity`` and ``muscle{1,2}.{max_isometric_force, activation_time,
    deactivation_time, tendon_slack_length}`` (:data:`FACTORS`), in SI units: floats, or arrays
    for :func:`~mt_gym.plant.params.plant_columns`."""
    values = {name: getattr(params, name) for name in _PLANT_FIELDS}
    for muscle in (1, 2):
        m = _muscle(params, muscle)
        for name in _MUSCLE_FIELDS:
            values[f"muscle{muscle}.{name}"] = getattr(m, name)
    return {k: v if np.ndim(v) else float(v) for k, v in values.items()}


_DISTRIBUTIONS = {"fixed": Fixed, "uniform": Uniform, "loguniform": LogUniform}


def as_randomization(value: ParameterRandomization | Mapping[str, Any] | bool | None,
                     ) -> ParameterRandomization | None:
    """``value`` as a :class:`ParameterRandomization`: an instance, ``None``/``False`` (none),
    ``True`` (the defaults), or a mapping as YAML files write it, e.g.
    ``{"mass": {"loguniform": [0.5, 2.0]}, "viscosity": null, "muscles": [1]}`` (a
    distribution may also be written ``{"kind": "loguniform", "low": 0.5, "high": 2.0}``, the
    form of ``dataclasses.asdict``); fields that a mapping leaves out keep their defaults. An
    empty mapping is refused: it would silently mean the full default randomisation."""
    if value is None or value is False:
        return None
    if value is True:
        return ParameterRandomization()
    if isinstance(value, ParameterRandomization):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"randomization must be a ParameterRandomization, a mapping, a bool or "
                         f"None, got {value!r}")
    if not value:
        raise ValueError("randomization={} names no factor: pass True for the default ranges, "
                         "or a mapping of the factors to draw")
    known = {f.name for f in fields(ParameterRandomization)}
    kwargs: dict[str, Any] = {}
    for name, spec in value.items():
        if name not in known:
            raise ValueError(f"randomization: unknown field {name!r}; valid: {sorted(known)}")
        if name == "muscles":
            try:
                kwargs[name] = tuple(spec)
            except TypeError:
                raise ValueError(f"randomization.muscles must be a list such as [1, 2], "
                                 f"got {spec!r}") from None
        elif spec is None or isinstance(spec, (Fixed, Uniform)):
            kwargs[name] = spec
        else:
            kwargs[name] = _distribution(name, spec)
    return ParameterRandomization(**kwargs)


def _distribution(name: str, spec: Any) -> Fixed | Uniform:
    """A factor distribution from ``{kind: args}`` or ``{"kind": kind, **fields}``."""
    if isinstance(spec, Mapping) and "kind" in spec:
        spec_fields = {k: v for k, v in spec.items() if k != "kind"}
        kind = spec["kind"]
        make = _DISTRIBUTIONS.get(kind)
        if make is not None:
            try:
                return make(**spec_fields)
            except TypeError as exc:
                raise ValueError(f"randomization.{name}: {exc}") from None
    elif isinstance(spec, Mapping) and len(spec) == 1:
        (kind, args), = spec.items()
        make = _DISTRIBUTIONS.get(kind)
        if make is not None:
            args = args if isinstance(args, (list, tuple)) else [args]
            try:
                return make(*args)
            except TypeError as exc:
                raise ValueError(f"randomization.{name}: {exc}") from None
    else:
        raise ValueError(f"randomization.{name} must be null or a one-key mapping such as "
                         f"{{uniform: [0.5, 1.5]}}, got {spec!r}")
    raise ValueError(f"randomization.{name}: distribution must be one of "
                     f"{sorted(_DISTRIBUTIONS)}, got {kind!r}")
