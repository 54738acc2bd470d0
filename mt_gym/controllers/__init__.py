"""Reference controllers (numpy only), all behind the ``predict()`` policy interface."""

from .activation import ActivationCompensated
from .base import ControlPeriodMismatchWarning, Policy, StateFeedback
from .lqr import LQRWeights, SwitchedLQR
from .mlp import MLPPolicy
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD
from .predictor import DelayCompensatedLQR
from .tracking import AccelerationTrackingLQR, JerkTrackingLQR, TrackingLQR

__all__ = ["AccelerationTrackingLQR", "ActivationCompensated", "CoarseControlPeriodWarning",
           "ControlPeriodMismatchWarning", "DelayCompensatedLQR", "JerkTrackingLQR", "LQRWeights",
           "MLPPolicy", "Policy", "StateFeedback", "SwitchedLQR", "SwitchedTanhPD", "TrackingLQR"]
