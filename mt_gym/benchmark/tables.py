"""Numbers and paths as the benchmark's tables and json files show them (one formatter for
both reports and the sweep)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

__all__ = ["json_safe"]


def format_number(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits; ``–`` for a missing value (``None``, NaN), ``∞``
    for an infinite one.

    >>> format_number(0.0123456), format_number(0.0123456, 4), format_number(None)
    ('0.0123', '0.01235', '–')
    """
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


def json_safe(x: Any) -> Any:
    """``x`` with NaN as ``None`` and infinities as ``"inf"`` / ``"-inf"`` (strict JSON)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [json_safe(v) for v in x]
    return x


def relative_link(path: Path, base: Path) -> str:
    """``path`` relative to the folder ``base`` (for a link in a README there), else as given."""
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)
