"""The envs' compiled module (``mt_gym/envs/_kernel/``), where it is built.

``mt_gym.envs._task_kernel`` holds what the task adds to the plant's exact step: the plain
task's whole step (:class:`~mt_gym.envs.columns.CompiledTask`) and the tracking references'
sinusoids (:func:`offset_and_rate`). It is used exactly where the plant's kernel is
(:func:`mt_gym.plant.compiled.kernel`: not with ``MT_GYM_KERNEL=numpy``, nor where the plant's is
not built), so that an env takes either the compiled or the numpy step throughout; the two give
the same bits.
"""

from __future__ import annotations

import warnings
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..plant import compiled
from ..variants.reference import WAVE_FIELDS, ReferenceSignal

__all__ = ["kernel", "offset_and_rate"]

_module, _import_error = compiled.optional_extension("._task_kernel", __package__)

_warned = False


def kernel() -> ModuleType | None:
    """The envs' compiled module, or None where the numpy step is to be used (a missing build
    warns once, as the plant's does)."""
    global _warned
    if compiled.kernel() is None:
        return None
    if _module is None and not _warned:
        _warned = True
        warnings.warn(f"mt_gym's compiled env step is not built ({_import_error}); using the "
                      "numpy step. Reinstall with a C compiler (gcc) to build it.",
                      RuntimeWarning, stacklevel=3)
    return _module


def offset_and_rate(signal: ReferenceSignal, t: ArrayLike
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:meth:`ReferenceSignal.offset_and_rate <mt_gym.variants.reference.ReferenceSignal.
    offset_and_rate>` in one pass of the compiled module where it is built (the same operations
    in the same order, with :mod:`mt_gym.portable`'s sine and cosine, so the same bits), else
    that method."""
    t = np.asarray(t, float)
    module = kernel()
    n, k = signal.amplitudes.shape
    if module is None or t.shape != (n,) or k >= 8:
        return signal.offset_and_rate(t)
    offset, rate = np.empty(n), np.empty(n)
    module.reference_values(*(np.ascontiguousarray(getattr(signal, f), dtype=np.float64)
                              for f in WAVE_FIELDS), np.ascontiguousarray(t), offset, rate, n, k)
    return offset, rate
