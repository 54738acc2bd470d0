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

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..checks import require_positive, require_positive_fields
from ..plant import MusculotendonParams, PlantParams

__all__ = ["Fixed", "Uniform", "LogUniform", "ParameterRandomization"]


@dataclass(frozen=True)
class Fixed:
    """The factor ``value``, every episode (draws nothing)."""

    value: float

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

    def sample(self, rng: np.random.Generator) -> float:
        return float(np.exp(rng.uniform(np.log(self.low), np.log(self.high))))


Distribution = Fixed | Uniform | LogUniform

#: Plant-level and per-muscle fields that can be randomised.
_PLANT_FIELDS = ("mass", "viscosity")
_MUSCLE_FIELDS = ("max_isometric_force", "activation_time", "deactivation_time",
                  "tendon_slack_length")


@dataclass(frozen=True)
class ParameterRandomization:
    """Distributions of the factors that scale the nominal parameters each episode.

    Each field is a distribution of a dimensionless factor (``None``: keep nominal). The
    per-muscle factors are drawn separately for each muscle, unless the field is given for one
    muscle only through ``muscle1_*`` / ``muscle2_*`` (see below). Draw order per episode:
    ``mass, viscosity``, then for muscle 1 and then muscle 2 ``F0M, τact, τdact, LsT`` (fields
    that are ``None`` draw nothing), all from the env's ``np_random``.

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

    def error_bound(self, nominal: PlantParams) -> float:
        """The smallest :attr:`~mt_gym.plant.PlantParams.error_bound` [m] of any plant this
        randomisation can draw from ``nominal``."""
        return min(p.error_bound for p in self.tendon_corners(nominal))

    def sample(self, nominal: PlantParams, rng: np.random.Generator) -> PlantParams:
        """The plant of one episode (draw order in the class docstring)."""
        mass = 1.0 if self.mass is None else self.mass.sample(rng)
        viscosity = 1.0 if self.viscosity is None else self.viscosity.sample(rng)
        per_muscle = {}
        for muscle in self.muscles:
            per_muscle[muscle] = {
                name: 1.0 if getattr(self, name) is None else getattr(self, name).sample(rng)
                for name in _MUSCLE_FIELDS
            }
        return self._apply(nominal, mass, viscosity, per_muscle)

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


def parameter_values(params: PlantParams) -> dict[str, float]:
    """The randomisable parameters of ``params`` as a flat dict (``info["params"]``):
    ``mass``, ``viscosity`` and ``muscle{1,2}.{max_isometric_force, activation_time,
    deactivation_time, tendon_slack_length}``, in SI units."""
    values = {name: float(getattr(params, name)) for name in _PLANT_FIELDS}
    for muscle in (1, 2):
        m = _muscle(params, muscle)
        for name in _MUSCLE_FIELDS:
            values[f"muscle{muscle}.{name}"] = float(getattr(m, name))
    return values


_DISTRIBUTIONS = {"fixed": Fixed, "uniform": Uniform, "loguniform": LogUniform}


def as_randomization(value: ParameterRandomization | dict[str, Any] | bool | None,
                     ) -> ParameterRandomization | None:
    """``value`` as a :class:`ParameterRandomization`: an instance, ``None``/``False`` (none),
    ``True`` (the defaults), or a mapping as YAML files write it, e.g.
    ``{"mass": {"loguniform": [0.5, 2.0]}, "viscosity": null, "muscles": [1]}``; fields that a
    mapping leaves out keep their defaults."""
    if value is None or value is False:
        return None
    if value is True:
        return ParameterRandomization()
    if isinstance(value, ParameterRandomization):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"randomization must be a ParameterRandomization, a mapping, a bool or "
                         f"None, got {value!r}")
    known = {f.name for f in fields(ParameterRandomization)}
    kwargs: dict[str, Any] = {}
    for name, spec in value.items():
        if name not in known:
            raise ValueError(f"randomization: unknown field {name!r}; valid: {sorted(known)}")
        if name == "muscles":
            kwargs[name] = tuple(spec)
        elif spec is None or isinstance(spec, (Fixed, Uniform)):
            kwargs[name] = spec
        elif isinstance(spec, dict) and len(spec) == 1:
            (kind, args), = spec.items()
            if kind not in _DISTRIBUTIONS:
                raise ValueError(f"randomization.{name}: distribution must be one of "
                                 f"{sorted(_DISTRIBUTIONS)}, got {kind!r}")
            args = args if isinstance(args, (list, tuple)) else [args]
            kwargs[name] = _DISTRIBUTIONS[kind](*args)
        else:
            raise ValueError(f"randomization.{name} must be null or a one-key mapping such as "
                             f"{{uniform: [0.5, 1.5]}}, got {spec!r}")
    return ParameterRandomization(**kwargs)
