"""Reference controllers (numpy only), all behind the ``predict()`` policy interface."""

from .base import ControlPeriodMismatchWarning, Policy, StateFeedback
from .lqr import LQRWeights, SwitchedLQR
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD

__all__ = ["CoarseControlPeriodWarning", "ControlPeriodMismatchWarning", "LQRWeights", "Policy",
           "StateFeedback", "SwitchedLQR", "SwitchedTanhPD"]
