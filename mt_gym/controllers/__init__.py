"""Reference controllers (numpy only), all behind the ``predict()`` policy interface."""

from .base import Policy
from .lqr import LQRWeights, SwitchedLQR
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD

__all__ = ["CoarseControlPeriodWarning", "LQRWeights", "Policy", "SwitchedLQR", "SwitchedTanhPD"]
