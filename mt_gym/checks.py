"""Argument checks shared by every layer: one message per kind of bad value.

The messages name the field (``SwitchedLQR.control_dt must be positive and finite, got -1``),
so that a bad value in a config file or on the command line says what to fix. This module
imports only the standard library and NumPy, so that every package, the plant included, can
use it.

The one rule set, for every layer (plant, env, controllers, RL, sweep, commands):

* a real number is a Python or NumPy integer or floating scalar; an integer is a Python or
  NumPy integer (a whole float only where a zoo file writes counts so: ``!!float 1e6``,
  ``whole_float=True``);
* a boolean is ``bool`` or ``np.bool_``, and never a number;
* complex numbers, strings, ``None`` and masked arrays are refused, not converted.

Converting silently (``True`` as a 1 s period, a complex action without its imaginary part,
``"0.5"`` parsed) would simulate something the caller did not mean. Each error is one line:
the field, what it must be, and the value given.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = ["interval", "is_integer", "is_real", "require_bool", "require_choice",
           "require_finite", "require_int", "require_non_negative", "require_non_negative_int",
           "require_number", "require_positive", "require_positive_fields", "require_positive_int",
           "require_real_array", "require_str"]


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number of the module's rule (NumPy scalars yes, booleans no).

    >>> is_real(np.int64(3)), is_real(True), is_real(2.5j)
    (True, False, False)
    """
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value: Any, *, whole_float: bool = False) -> bool:
    """Whether ``value`` is an integer of the module's rule (``whole_float``: a finite float
    with no fractional part counts too).

    >>> is_integer(np.int32(2)), is_integer(True), is_integer(1e6), is_integer(1e6, whole_float=True)
    (True, False, False, True)
    """
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Integral):
        return True
    return (whole_float and isinstance(value, numbers.Real) and math.isfinite(value)
            and float(value).is_integer())


def interval(minimum: float | None = None, maximum: float | None = None,
             low_open: bool = False, high_open: bool = False) -> str:
    """The range ``[minimum, maximum]`` as the messages spell it (`` in (0, 1]``, `` >= 1``).

    >>> interval(0, 1, high_open=True), interval(1), interval(None, 0)
    (' in [0, 1)', ' >= 1', ' <= 0')
    """
    if minimum is not None and maximum is not None:
        return f" in {'(' if low_open else '['}{minimum}, {maximum}{')' if high_open else ']'}"
    if minimum is not None:
        return f" {'>' if low_open else '>='} {minimum}"
    if maximum is not None:
        return f" {'<' if high_open else '<='} {maximum}"
    return ""


def _inside(value: float, minimum: float | None, maximum: float | None, low_open: bool,
            high_open: bool) -> bool:
    return ((minimum is None or (value > minimum if low_open else value >= minimum))
            and (maximum is None or (value < maximum if high_open else value <= maximum)))


def require_bool(name: str, value: Any) -> bool:
    """``value`` as a Python bool if it is ``bool`` or ``np.bool_`` (not 0 or 1, not ``"yes"``).

    >>> require_bool("resume", 1)
    Traceback (most recent call last):
    ...
    ValueError: resume must be true or false, got 1
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return bool(value)


def require_int(name: str, value: Any, minimum: int | None = None, maximum: int | None = None,
                *, whole_float: bool = False) -> int:
    """``value`` as a Python int if it is an integer (:func:`is_integer`) in ``[minimum,
    maximum]``, else a ``ValueError`` naming ``name``.

    >>> require_int("n_timesteps", 2e5, 0, whole_float=True)
    200000
    >>> require_int("threads", 0, 1)
    Traceback (most recent call last):
    ...
    ValueError: threads must be an integer >= 1, got 0
    """
    if not (is_integer(value, whole_float=whole_float)
            and _inside(value, minimum, maximum, False, False)):
        raise ValueError(f"{name} must be an integer{interval(minimum, maximum)}, got {value!r}")
    return int(value)


def require_number(name: str, value: Any, minimum: float | None = None,
                   maximum: float | None = None, *, low_open: bool = False,
                   high_open: bool = False) -> float:
    """``value`` as a Python float (as :func:`require_finite` converts it) if it is a finite
    real number in the range (bounds closed unless ``low_open``/``high_open``), else a
    ``ValueError`` naming ``name``.

    >>> require_number("rest_fraction", 1.0, 0, 1, high_open=True)
    Traceback (most recent call last):
    ...
    ValueError: rest_fraction must be a finite number in [0, 1), got 1.0
    """
    number = _real(name, value)
    if not (math.isfinite(number) and _inside(number, minimum, maximum, low_open, high_open)):
        raise ValueError(f"{name} must be a finite number"
                         f"{interval(minimum, maximum, low_open, high_open)}, got {value!r}")
    return number


def require_choice(name: str, value: Any, choices: Any) -> Any:
    """``value`` if it is one of ``choices``, else a ``ValueError`` naming ``name`` and them.

    >>> require_choice("algo", "td3", ("ppo", "sac"))
    Traceback (most recent call last):
    ...
    ValueError: algo must be one of ['ppo', 'sac'], got 'td3'
    """
    if isinstance(value, (bool, np.bool_)) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def require_str(name: str, value: Any) -> str:
    """``value`` if it is a string, else a ``ValueError`` naming ``name``."""
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _real(name: str, value: Any) -> float:
    """``value`` as a Python float, or ValueError if it is no real number. A NumPy float of
    fewer than 64 bits becomes the float of its shortest decimal form: it holds only 3 or 7
    digits, so ``np.float32(0.01)`` means 0.01, not 0.009999999776 (which would make a 3 s
    horizon no whole number of 10 ms periods)."""
    if not is_real(value):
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
        if not all(is_real(v) for v in array.ravel()):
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
    if not is_integer(value) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def require_positive_int(name: str, value: Any) -> int:
    """``value`` if it is an integer >= 1 (not a boolean), else a ``ValueError`` naming ``name``."""
    if not is_integer(value) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
