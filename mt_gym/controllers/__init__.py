"""Reference controllers (numpy only), all behind the ``predict()`` policy interface."""

from .base import ControlPeriodMismatchWarning, Policy, StateFeedback
from .lqr import LQRWeights, SwitchedLQR
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD
from .predictor import DelayCompensatedLQR
from .tracking import AccelerationTrackingLQR, TrackingLQR

__all__ = ["AccelerationTrackingLQR", "CoarseControlPeriodWarning", "ControlPeriodMismatchWarning",
           "DelayCompensatedLQR", "LQRWeights", "Policy", "StateFeedback", "SwitchedLQR",
           "SwitchedTanhPD", "TrackingLQR"]
