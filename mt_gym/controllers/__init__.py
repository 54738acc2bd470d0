"""Reference controllers (numpy only), all behind the ``predict()`` policy interface."""

from .base import Policy
from .pd import CoarseControlPeriodWarning, SwitchedTanhPD

__all__ = ["CoarseControlPeriodWarning", "Policy", "SwitchedTanhPD"]
