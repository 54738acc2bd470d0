"""Reference controllers (numpy only), all :class:`Policy` subclasses: ``act`` and ``reset``, and
SB3's ``predict()`` derived from them."""

from .activation import ActivationCompensated
from .base import ControlPeriodMismatchWarning, LQRBased, Policy, Predictor, StateFeedback, split_signed
from .lqr import LQRWeights, SwitchedLQR
from .mlp import MLPPolicy
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD
from .predictor import DelayCompensatedLQR
from .tracking import AccelerationTrackingLQR, JerkTrackingLQR, TrackingLQR

__all__ = ["AccelerationTrackingLQR", "ActivationCompensated", "CoarseControlPeriodWarning",
           "ControlPeriodMismatchWarning", "DelayCompensatedLQR", "JerkTrackingLQR", "LQRBased", "LQRWeights",
           "MLPPolicy", "Policy", "Predictor", "StateFeedback", "SwitchedLQR", "SwitchedTanhPD",
           "TrackingLQR", "split_signed"]
