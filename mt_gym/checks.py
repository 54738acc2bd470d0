"""Argument checks shared by every layer: one message per kind of bad value.

The messages name the field (``SwitchedLQR.control_dt must be positive and finite, got -1``),
so that a bad value in a config file or on the command line says what to fix. This module
imports only the standard library and NumPy, so that every package, the plant included, can
use it.

Real numbers are Python's and NumPy's integer and floating types. ``bool`` (an ``int`` to
Python), complex numbers, strings and masked arrays are refused everywhere: converting them
silently (``True`` as a 1 s period, a complex action without its imaginary part, ``"0.5"``
parsed) would simulate something the caller did not mean.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = []  # internal to the package


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _real(name: str, value: Any) -> float:
    """``value`` as a Python float, or ValueError if it is no real number. A NumPy float of
    fewer than 64 bits becomes the float of its shortest decimal form: it holds only 3 or 7
    digits, so ``np.float32(0.01)`` means 0.01, not 0.009999999776 (which would make a 3 s
    horizon no whole number of 10 ms periods)."""
    if not _is_real(value):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    if isinstance(value, np.floating) and value.itemsize < 8:
        return float(str(value))
    return float(value)


def require_finite(name: str, value: Any) -> float:
    """``value`` as a Python float if it is a finite real number, else a ``ValueError`` that
    names ``name``.

    >>> require_finite("options['error']", np.float32(0.05))
    0.05
    >>> require_finite("options['error']", "0.05")
    Traceback (most recent call last):
    ...
    ValueError: options['error'] must be a real number, got '0.05' (str)
    """
    number = _real(name, value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def require_positive(name: str, value: Any) -> float:
    """``value`` as a Python float if it is a real number, finite and > 0, else a
    ``ValueError`` that names ``name``. NumPy scalars count as numbers; booleans do not.

    >>> require_positive("dt", 0.01)
    0.01
    >>> require_positive("dt", 0.0)
    Traceback (most recent call last):
    ...
    ValueError: dt must be positive and finite, got 0.0
    """
    number = _real(name, value)
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return number


def require_non_negative(name: str, value: Any) -> float:
    """``float(value)`` if it is a real number, finite and >= 0, else a ``ValueError`` that
    names ``name`` (NumPy scalars count as numbers; booleans do not).

    >>> require_non_negative("weight", -1)
    Traceback (most recent call last):
    ...
    ValueError: weight must be finite and >= 0, got -1
    """
    number = _real(name, value)
    if not (math.isfinite(number) and number >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return number


def require_positive_fields(obj: Any, names: tuple[str, ...] | None = None) -> None:
    """:func:`require_positive` on the fields ``names`` of the dataclass ``obj`` (default: every
    field but a nested dataclass, and but ``None`` where ``None`` is the field's default, i.e.
    "derive it"), each named ``Type.field`` in the message. Each field is set to the Python
    float checked, so that a dataclass built from NumPy scalars equals (and serialises to JSON
    like) one built from floats."""
    import dataclasses

    kind = type(obj).__name__
    optional = {f.name for f in dataclasses.fields(obj) if f.default is None}
    for name in names or tuple(f.name for f in dataclasses.fields(obj) if f.init):
        value = getattr(obj, name)
        if names is None and ((value is None and name in optional)
                              or dataclasses.is_dataclass(value)):
            continue
        object.__setattr__(obj, name, require_positive(f"{kind}.{name}", value))


def require_real_array(name: str, value: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``value`` as a new float64 array of ``shape`` with finite entries, or a ``ValueError``
    naming ``name``: booleans, complex numbers, strings, objects and masked arrays are refused,
    not converted."""
    if isinstance(value, np.ma.MaskedArray):
        raise ValueError(f"{name} must be a plain array, got a masked array (fill it first)")
    if isinstance(value, np.ndarray):
        array = value
    else:
        try:
            array = np.asarray(value, dtype=object)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
        if not all(_is_real(v) for v in array.ravel()):
            raise ValueError(f"{name} must hold real numbers only, got {value!r}")
        array = array.astype(np.float64) if array.size else np.zeros(array.shape)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got dtype {array.dtype}")
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    out = np.array(array, dtype=np.float64)  # a copy: never the caller's array
    if not np.isfinite(out).all():
        raise ValueError(f"{name} must be finite, got {out.tolist()}")
    return out


def require_non_negative_int(name: str, value: Any) -> int:
    """``value`` if it is an integer >= 0 (not a boolean), else a ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def require_positive_int(name: str, value: Any) -> int:
    """``value`` if it is an integer >= 1 (not a boolean), else a ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
