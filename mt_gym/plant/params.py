"""Physical parameters of the agonist-antagonist plant, as frozen, validated dataclasses.

All quantities are SI. The paper prints the lengths ``L0M = 0.2703`` and ``LsT = 0.0604`` with
the unit "[cm]", but read literally (lengths in cm, positions in m) the tendon stiffness grows
100x and no PD gains make the linearisations (22) Hurwitz; used as plain SI numbers (metres) the
paper's design procedure works. The numbers are therefore used as printed, in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import require_positive_fields

__all__ = ["MusculotendonParams", "PlantParams", "TENDON_STIFFNESS_FACTOR", "plant_columns"]

#: Zajac's (1989) linear tendon stiffness in normalised units: ``k̃T = 30 L0M / LsT``.
TENDON_STIFFNESS_FACTOR = 30.0

#: Fibre-length range, as a fraction of ``L0M``, in which the active force-length curve of a
#: Hill-type muscle is appreciably non-zero (Zajac 1989, Fig. 4). Case I idealises the curve as
#: flat; outside this range that idealisation has no physiological meaning, so the mass is said to
#: leave its feasible range there.
FIBRE_LENGTH_RANGE = (0.5, 1.5)


@dataclass(frozen=True)
class MusculotendonParams:
    """One Zajac (1989) case-I musculotendon actuator, eqs. (1) and (6).

    Defaults are the paper's Brachioradialis values (Cavallaro et al. 2006) with Zajac's time
    constants.

    Parameters
    ----------
    optimal_fiber_length : float
        ``L0M`` [m], optimal muscle-fibre length (printed as 0.2703 "cm", used in metres).
    tendon_slack_length : float
        ``LsT`` [m], tendon slack length (printed as 0.0604 "cm", used in metres).
    max_isometric_force : float
        ``F0M`` [N], maximum isometric active force.
    time_scale : float
        ``τc`` [s], Zajac's time-scaling factor, ``τc = L0M / Vm``.
    activation_time : float
        ``τact`` [s], activation time constant (full excitation, ``u = 1``).
    deactivation_time : float
        ``τdact`` [s], deactivation time constant (``u = 0``); must exceed ``τact``.

    Raises
    ------
    ValueError
        If a value is not positive and finite, or ``β = τact/τdact`` is not in (0, 1);
        the message names the field.

    Examples
    --------
    >>> m = MusculotendonParams()
    >>> round(m.stiffness), round(m.force_rate_per_activation)
    (50454, 136376)
    >>> round(m.c1, 6), round(m.c2, 4), round(m.c3, 4)
    (20.0, 46.6667, 66.6667)
    """

    optimal_fiber_length: float = 0.2703
    tendon_slack_length: float = 0.0604
    max_isometric_force: float = 101.58
    time_scale: float = 0.1
    activation_time: float = 0.015
    deactivation_time: float = 0.050

    def __post_init__(self) -> None:
        require_positive_fields(self)
        if not self.beta < 1.0:
            raise ValueError(
                "MusculotendonParams.deactivation_time must exceed activation_time so that "
                f"beta = activation_time/deactivation_time lies in (0, 1), got beta={self.beta!r}"
            )

    @property
    def max_shortening_velocity(self) -> float:
        """``Vm = L0M / τc`` [m/s]."""
        return self.optimal_fiber_length / self.time_scale

    @property
    def stiffness(self) -> float:
        """``k = 30 F0M / LsT`` [N/m], the coefficient of ``V^MT`` in eq. (6)."""
        return TENDON_STIFFNESS_FACTOR * self.max_isometric_force / self.tendon_slack_length

    @property
    def force_decay_rate(self) -> float:
        """``b = 30 Vm / LsT`` [1/s], the coefficient of ``-F^T`` in eq. (6)."""
        return TENDON_STIFFNESS_FACTOR * self.max_shortening_velocity / self.tendon_slack_length

    @property
    def force_rate_per_activation(self) -> float:
        """``g = 30 F0M Vm / LsT`` [N/s], the coefficient of ``a`` in eq. (6)."""
        return self.stiffness * self.max_shortening_velocity

    @property
    def beta(self) -> float:
        """``β = τact / τdact`` [-], eq. (1)."""
        return self.activation_time / self.deactivation_time

    @property
    def c1(self) -> float:
        """``c1 = β / τact`` [1/s], activation decay rate at zero excitation, eq. (14)."""
        return self.beta / self.activation_time

    @property
    def c2(self) -> float:
        """``c2 = (1 - β) / τact`` [1/s], eq. (14)."""
        return (1.0 - self.beta) / self.activation_time

    @property
    def c3(self) -> float:
        """``c3 = 1 / τact`` [1/s], eq. (14)."""
        return 1.0 / self.activation_time


@dataclass(frozen=True)
class PlantParams:
    """The mass of eq. (8) between two musculotendon actuators, Fig. 2.

    The paper gives neither the total length ``L`` nor the target ``xd``. The defaults place the
    target where both actuators have their fibres at optimal length and their tendons at slack
    length, ``xd = L0M + LsT`` of actuator 1 and ``L = xd + L0M + LsT`` of actuator 2, so the
    target is the natural middle of the stroke. The actuator lengths are ``L1MT = x1`` and
    ``L2MT = L - x1`` (eq. 10). The mass is in its feasible range while both fibre lengths
    ``LMT - LsT`` stay within ``[0.5, 1.5] L0M`` (the range of the active force-length curve;
    with the defaults ``|x̃1| <= 0.135 m``).

    Parameters
    ----------
    muscle1, muscle2 : MusculotendonParams
        Actuator 1 (agonist, ``u1``) and actuator 2 (antagonist, ``u2``).
    mass : float
        ``M`` [kg].
    viscosity : float
        ``Fv`` [N s/m] (printed "Kg m/s").
    length : float or None
        ``L`` [m], distance between the two actuator origins; ``None`` picks the default above.
    target : float or None
        ``xd`` [m], desired length of actuator 1; ``None`` picks the default above.

    Raises
    ------
    ValueError
        If a value is not positive and finite, if ``xd`` is not inside the feasible range, or if
        the feasible range is empty; the message names the field.

    Examples
    --------
    >>> p = PlantParams()
    >>> round(p.target, 4), round(p.length, 4)
    (0.3307, 0.6614)
    >>> [round(e, 5) for e in p.error_range]
    [-0.13515, 0.13515]
    """

    muscle1: MusculotendonParams = field(default_factory=MusculotendonParams)
    muscle2: MusculotendonParams = field(default_factory=MusculotendonParams)
    mass: float = 3.8
    viscosity: float = 1.0
    length: float | None = None
    target: float | None = None

    def __post_init__(self) -> None:
        for name in ("muscle1", "muscle2"):
            if not isinstance(getattr(self, name), MusculotendonParams):
                raise ValueError(f"PlantParams.{name} must be a MusculotendonParams")
        m1, m2 = self.muscle1, self.muscle2
        require_positive_fields(self)  # the given values, before defaults derive from them
        target = self.target
        if target is None:
            target = m1.optimal_fiber_length + m1.tendon_slack_length
            object.__setattr__(self, "target", target)
        if self.length is None:
            object.__setattr__(
                self, "length", target + m2.optimal_fiber_length + m2.tendon_slack_length
            )
        lo, hi = self._x1_range()
        if not lo < hi:
            raise ValueError(
                f"PlantParams.length={self.length!r} leaves no position at which both fibres lie "
                f"within {FIBRE_LENGTH_RANGE} x L0M"
            )
        if not lo < target < hi:
            raise ValueError(
                f"PlantParams.target={self.target!r} must lie in the feasible range ({lo}, {hi}) m"
            )

    def _x1_range(self) -> tuple[float, float]:
        m1, m2 = self.muscle1, self.muscle2
        assert self.length is not None  # set by __post_init__
        rmin, rmax = FIBRE_LENGTH_RANGE
        low = (m1.tendon_slack_length + rmin * m1.optimal_fiber_length,
               self.length - m2.tendon_slack_length - rmax * m2.optimal_fiber_length)
        high = (m1.tendon_slack_length + rmax * m1.optimal_fiber_length,
                self.length - m2.tendon_slack_length - rmin * m2.optimal_fiber_length)
        if np.ndim(low[0]) or np.ndim(low[1]):  # plant_columns: one range per column
            return np.maximum(*low), np.minimum(*high)
        return max(low), min(high)

    @property
    def error_range(self) -> tuple[float, float]:
        """Feasible range ``(low, high)`` [m] of the error ``x̃1 = xd - x1``."""
        lo, hi = self._x1_range()
        assert self.target is not None  # set by __post_init__
        return self.target - hi, self.target - lo

    @property
    def error_bound(self) -> float:
        """Largest ``|x̃1|`` [m] that is feasible on both sides of the target."""
        lo, hi = self.error_range
        return min(-lo, hi)

    @property
    def error_scale(self) -> float:
        """Largest feasible ``|x̃1|`` [m] on either side of the target: the error's
        observation scale and the benchmark cost's ``e_ref``."""
        lo, hi = self.error_range
        return max(-lo, hi)


def plant_columns(mass: Any, viscosity: Any, length: float, target: float,
                  muscle1: dict[str, Any], muscle2: dict[str, Any]) -> PlantParams:
    """Many plants at once: a :class:`PlantParams` whose fields are arrays of shape (n,) (the
    geometry ``length``, ``target`` shared), so that every derived quantity (``stiffness``,
    ``c1``, ``error_range``, ...) and :func:`~mt_gym.plant.dynamics.mechanical_matrices`
    evaluate, by the same formulas, for all n plants in one numpy operation each.

    Nothing is validated (``__post_init__`` is skipped): each column must be a valid plant,
    as the domain randomisation guarantees by checking the corners of its ranges. Use it only
    to compute; the plants as objects are ``PlantParams(...)`` of the same values.

    Parameters
    ----------
    mass, viscosity : ndarray, shape (n,)
    length, target : float
    muscle1, muscle2 : dict
        Every field of :class:`MusculotendonParams`, each an array of shape (n,) or a float.
    """
    def unchecked(cls: type, values: dict[str, Any]) -> Any:
        obj: Any = object.__new__(cls)
        for name, value in values.items():
            object.__setattr__(obj, name, value)
        return obj

    return unchecked(PlantParams, {
        "muscle1": unchecked(MusculotendonParams, muscle1),
        "muscle2": unchecked(MusculotendonParams, muscle2),
        "mass": mass, "viscosity": viscosity, "length": length, "target": target})
