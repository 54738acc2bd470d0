"""The analytic controllers (numpy only), all :class:`Policy` subclasses: ``act`` and ``reset``, and
SB3's ``predict()`` derived from them."""

from .activation import ActivationCompensated
from .base import ControlPeriodMismatchWarning, LQRBased, Policy, Predictor, StateFeedback, split_signed
from .integral import IntegralTrackingLQR, PredictedObservation
from .lqr import LQRWeights, SwitchedLQR
from .mlp import MLPPolicy
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD
from .predictor import DelayCompensatedLQR
from .tracking import AccelerationTrackingLQR, JerkTrackingLQR, TrackingLQR

__all__ = ["AccelerationTrackingLQR", "ActivationCompensated", "CoarseControlPeriodWarning",
           "ControlPeriodMismatchWarning", "DelayCompensatedLQR", "IntegralTrackingLQR",
           "JerkTrackingLQR", "LQRBased", "LQRWeights", "MLPPolicy", "Policy",
           "PredictedObservation", "Predictor", "split_signed", "StateFeedback", "SwitchedLQR",
           "SwitchedTanhPD", "TrackingLQR"]
