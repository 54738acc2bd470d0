"""The one comparison of two compiled JAX programs, for the gymnax checks in and out of the
test suite (``tests/test_jax_gymnax.py``, ``tests/packaging/check_gymnax.py``): numpy only, so
that it imports in the gymnax venv as well."""

from __future__ import annotations

import numpy as np


def close(a, b) -> None:
    """Equal flags, and numbers to their type's round-off: the programs compared are compiled
    apart (XLA may fuse an operation differently, moving the last bit)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "b":
        np.testing.assert_array_equal(a, b)
    else:
        np.testing.assert_allclose(a, b, rtol=1e-6 if a.dtype == np.float32 else 1e-12,
                                   atol=1e-30)
