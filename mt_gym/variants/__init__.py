"""Task variants of ``AgonistAntagonist-v0``: tracking, plant randomisation or mismatch,
external disturbances and imperfect sensing, as specifications the envs compose.

Gymnasium-free; the envs (:mod:`mt_gym.envs.variant_batch`) apply them, the plant and the task
functions stay as they are. :class:`Variants` bundles one env's choices.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..plant import PlantParams
from .disturbance import Disturbance, as_disturbance
from .randomization import (
    Fixed,
    LogUniform,
    ParameterRandomization,
    Uniform,
    as_randomization,
    parameter_values,
)
from .reference import (
    RandomReference,
    Reference,
    SineReference,
    StepReference,
    as_reference,
)
from .sensing import SensorModel

__all__ = ["VariantKwargs", "Reference", "StepReference", "SineReference", "RandomReference",
           "ParameterRandomization", "Fixed", "Uniform", "LogUniform", "Disturbance",
           "parameter_values", "Variants"]


@dataclass(frozen=True)
class VariantKwargs:
    """The env keyword arguments that select a task variant, as given: instances, or the
    mappings YAML files hold (:class:`mt_gym.envs.config.EnvKwargs` adds the plant and task
    ones)."""

    reference: Reference | dict[str, Any] | None = None
    """tracking target ``xd + r(t)`` (a :class:`Reference` or ``{"kind": ...}``)"""
    randomization: ParameterRandomization | dict[str, Any] | bool | None = None
    """plant parameters drawn per episode (``True``: the default ranges)"""
    disturbance: Disturbance | dict[str, Any] | None = None
    """external force on the mass"""
    observation_noise: float | Sequence[float] = 0.0
    """standard deviation of the sensor noise, in observation units"""
    observation_delay: int | Sequence[int] = 0
    """sensor delay in control periods, or ``[low, high]``: drawn per episode"""


@dataclass(frozen=True)
class Variants:
    """The variant settings of one env; all ``None`` is the paper's regulation task.

    Attributes
    ----------
    reference : Reference or None
        Tracking target ``xd(t) = xd + r(t)``.
    randomization : ParameterRandomization or None
        Plant of each episode, from the nominal ``params``.
    disturbance : Disturbance or None
        External force on the mass.
    sensor : SensorModel or None
        Observation noise and delay.
    """

    reference: Reference | None = None
    randomization: ParameterRandomization | None = None
    disturbance: Disturbance | None = None
    sensor: SensorModel | None = None

    @classmethod
    def create(cls, kwargs: VariantKwargs) -> Variants:
        """From the env's keyword arguments (instances, or the mappings YAML files hold)."""
        return cls(as_reference(kwargs.reference), as_randomization(kwargs.randomization),
                   as_disturbance(kwargs.disturbance),
                   SensorModel.create(kwargs.observation_noise, kwargs.observation_delay))

    @property
    def active(self) -> bool:
        return any(v is not None for v in (self.reference, self.randomization,
                                           self.disturbance, self.sensor))

    @property
    def noise_width(self) -> int:
        """Normal numbers each sample draws: six for noisy sensors, one for a noise force."""
        sensors = 6 if self.sensor is not None and self.sensor.noisy else 0
        force = 1 if self.disturbance is not None and self.disturbance.needs_noise else 0
        return sensors + force

    def check(self, params: PlantParams, reset_error: float) -> None:
        """ValueError naming the setting if the start states could leave the feasible range:
        ``reset_error`` plus the reference's largest offset must stay inside the error bound
        of every plant the randomisation can draw."""
        bound = params.error_bound
        if self.randomization is not None:
            self.randomization.check(params)
            bound = self.randomization.error_bound(params)
        offset = 0.0 if self.reference is None else self.reference.max_offset
        if not reset_error + offset < bound:
            what = "reference max offset + reset_error" if offset else "reset_error"
            raise ValueError(
                f"{what} = {reset_error + offset:g} m must be smaller than the feasible error "
                f"bound {bound:g} m of every plant the variant can produce")
