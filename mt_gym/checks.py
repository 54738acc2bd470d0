"""Argument checks shared by every layer: one message per kind of bad value.

The messages name the field (``SwitchedLQR.control_dt must be positive and finite, got -1``),
so that a bad value in a config file or on the command line says what to fix. This module
imports only the standard library, so that every package, the plant included, can use it.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

__all__: list[str] = []  # internal to the package


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def require_positive(name: str, value: Any) -> float:
    """``float(value)`` if it is a real number, finite and > 0, else a ``ValueError`` that names
    ``name``. NumPy scalars count as numbers; booleans do not.

    >>> require_positive("dt", 0.01)
    0.01
    >>> require_positive("dt", 0.0)
    Traceback (most recent call last):
    ...
    ValueError: dt must be positive and finite, got 0.0
    """
    if not _is_real(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return float(value)


def require_non_negative(name: str, value: Any) -> float:
    """``float(value)`` if it is a real number, finite and >= 0, else a ``ValueError`` that
    names ``name`` (NumPy scalars count as numbers; booleans do not).

    >>> require_non_negative("weight", -1)
    Traceback (most recent call last):
    ...
    ValueError: weight must be finite and >= 0, got -1
    """
    if not _is_real(value) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return float(value)


def require_positive_fields(obj: Any, names: tuple[str, ...] | None = None) -> None:
    """:func:`require_positive` on the fields ``names`` of the dataclass ``obj`` (default: every
    field whose value is neither ``None`` nor a nested dataclass), each named
    ``Type.field`` in the message."""
    import dataclasses

    kind = type(obj).__name__
    for name in names or tuple(f.name for f in dataclasses.fields(obj)):
        value = getattr(obj, name)
        if names is None and (value is None or dataclasses.is_dataclass(value)):
            continue
        require_positive(f"{kind}.{name}", value)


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
