"""The compiled exact step, where it is built, and the numpy step otherwise.

``mt_gym.plant._kernel`` (C: ``_kernel.c`` and ``_kernel_core.h`` next to this file, built by
``pip install`` where a C compiler is found) evaluates the affine map of
:func:`mt_gym.plant.zoh.advance_columns` (one plant, or a plant per column), from the constants
of the same :class:`~mt_gym.plant.zoh.ExactStep` (packed here, derived nowhere else), in one
vectorised loop over the columns. It advances the plant only; the envs' compiled step
(``mt_gym/envs/_kernel/``) includes the same loop. The numpy functions stay the reference and
the fallback: without the kernel, or with the environment variable ``MT_GYM_KERNEL=numpy``,
:func:`advance_columns` is those functions, and the first call without a built kernel warns
once.

The two give the same bits (``tests/test_portable.py``): the numpy step does the kernel's
operations in the kernel's order, with :mod:`mt_gym.portable`'s exponential. Every column's
result is the same whatever the batch and the instruction set, so a sub-env of the vector env
and the single env give the same bits on either path.
"""

from __future__ import annotations

import importlib
import os
import warnings
import weakref
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from .stacked import StackedExactStep
from .zoh import ExactStep

__all__ = ["ENV_VAR", "advance_columns", "kernel", "optional_extension", "pack", "status"]

#: Environment variable: ``numpy`` makes every env use the numpy step even where the kernel is
#: built (the tests run the envs both ways).
ENV_VAR = "MT_GYM_KERNEL"

def optional_extension(name: str, package: str) -> tuple[ModuleType | None, ImportError | None]:
    """The C extension ``name`` of ``package``, or ``None`` and why: not built where the
    install had no compiler or the build failed. Imported by name, so that the type checker
    sees a module, not its source."""
    try:
        return importlib.import_module(name, package), None
    except ImportError as error:
        return None, error


_module, _import_error = optional_extension("._kernel", __package__)

_warned = False
_packed: weakref.WeakKeyDictionary[ExactStep, NDArray[np.float64]] = weakref.WeakKeyDictionary()


def _numpy_forced() -> bool:
    """True where ``MT_GYM_KERNEL=numpy`` asks for the numpy step."""
    return os.environ.get(ENV_VAR, "").strip().lower() == "numpy"


def kernel() -> ModuleType | None:
    """The compiled module, or None where the numpy step is to be used: ``MT_GYM_KERNEL=numpy``,
    or the kernel is not built (then a ``RuntimeWarning`` says so, once per process)."""
    global _warned
    if _numpy_forced():
        return None
    if _module is None and not _warned:
        _warned = True
        warnings.warn(
            f"mt_gym's compiled kernel is not built ({_import_error}); using the numpy step, "
            "several times slower. Reinstall with a C compiler (gcc) to build it.",
            RuntimeWarning,
            stacklevel=3,
        )
    return _module


def status() -> str:
    """One line saying which step the envs use and why (for reports and ``bench-env``)."""
    if _numpy_forced():
        return f"numpy step ({ENV_VAR}=numpy)"
    if _module is None:
        return f"numpy step (compiled kernel not built: {_import_error})"
    return "compiled kernel (one thread)"


def pack(step: ExactStep) -> NDArray[np.float64]:
    """The constants of ``step`` in the kernel's layout (``_kernel_core.h``, ``P_*``), cached."""
    packed = _packed.get(step)
    if packed is None:
        lam, exp_lam, c1, c2, c3 = step._scalars
        packed = np.concatenate(([step.dt], lam, exp_lam, c1, c2, c3, step._affine_map.ravel()))
        packed.flags.writeable = False
        _packed[step] = packed
    return packed


def advance_columns(physics: ExactStep | StackedExactStep, x: NDArray[np.float64],
                    u: NDArray[np.float64]) -> NDArray[np.float64]:
    """``physics.advance_columns(x, u)``, compiled where the kernel is built.

    Parameters
    ----------
    physics : ExactStep or StackedExactStep
    x : ndarray, shape (6, n)
    u : ndarray, shape (2, n)
        Excitations in [0, 1].

    Returns
    -------
    ndarray, shape (6, n)
        A new array.
    """
    module = kernel()
    if module is None:
        return physics.advance_columns(x, u)
    x = np.ascontiguousarray(x, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    n = x.shape[1]
    if x.shape != (6, n) or u.shape != (2, n):
        raise ValueError(f"x must have shape (6, n) and u (2, n), got {x.shape} and {u.shape}")
    out = np.empty((6, n))
    if isinstance(physics, StackedExactStep):
        if physics.num_columns != n:
            raise ValueError(f"physics has {physics.num_columns} columns, x has {n}")
        module.plant_step(np.array([physics.dt]), physics.kernel_constants(), x, u, out, n)
    else:
        module.plant_step(pack(physics), None, x, u, out, n)
    return out
