r"""Root locus of the characteristic equation (23) of each subsystem as one gain varies.

With the other gains fixed, the varied gain ``k`` (``kp`` or ``kv``) enters ``A_i`` as a rank-one
term, ``A_i(k) = A_i(0) + k\, r_i e_j^\top`` (``j = 1`` for ``kp``, 2 for ``kv``; ``r_i`` is
``±c_{3i} μ_i e_{4+i}``). Hence eq. (23) is

.. math::

    \det(\lambda I - A_i(k)) = \det(\lambda I - A_i(0))\,\big(1 + k\, G_i(\lambda)\big), \qquad
    G_i(\lambda) = -e_j^\top (\lambda I - A_i(0))^{-1} r_i,

the negative-feedback root-locus form that python-control's ``root_locus_map`` takes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..plant import PlantParams
from .stability import GainsLike, PDGains, closed_loop_matrices

__all__ = ["RootLocus", "root_locus"]


@dataclass(frozen=True)
class RootLocus:
    """Closed-loop poles of one subsystem of eq. (22) along a gain sweep.

    One gain varies, the other is held (:func:`root_locus`): the root locus of the
    characteristic equation (23) by which the paper chooses gains meeting condition (24).

    Attributes
    ----------
    region : int
        1 or 2.
    gain : str
        ``"kp"`` [1/m] or ``"kv"`` [s/m].
    values : ndarray, shape (m,)
        Swept gain values.
    poles : ndarray, shape (m, 6), complex
        Roots of eq. (23) at each value [1/s].
    """

    region: int
    gain: str
    values: NDArray[np.float64]
    poles: NDArray[np.complex128]

    def hurwitz_interval(self) -> tuple[float, float] | None:
        """Smallest and largest swept value at which all poles lie in the open left half-plane."""
        ok = self.values[np.all(self.poles.real < 0.0, axis=1)]
        return (float(ok.min()), float(ok.max())) if ok.size else None


def loop_transfer(params: PlantParams, gains: GainsLike, region: int, gain: str):
    """The ``control.StateSpace`` ``G_i`` whose negative-feedback root locus is eq. (23)."""
    import control as ct

    if region not in (1, 2):
        raise ValueError(f"region must be 1 or 2, got {region!r}")
    if gain not in ("kp", "kv"):
        raise ValueError(f"gain must be 'kp' or 'kv', got {gain!r}")
    g = PDGains.of(gains)
    # A_i is affine in the varied gain; PDGains refuses 0, so A_i(0) is extrapolated from 1 and 2.
    A_one = closed_loop_matrices(params, replace(g, **{gain: 1.0}))[region - 1]
    A_two = closed_loop_matrices(params, replace(g, **{gain: 2.0}))[region - 1]
    A0, R = 2.0 * A_one - A_two, A_two - A_one
    j = 0 if gain == "kp" else 1
    e = np.zeros((1, 6))
    e[0, j] = 1.0
    # R = R[:, j] e_j^T, so det(λI - A0 - kR) = det(λI - A0) (1 - k e_j^T (λI - A0)^{-1} R[:, j]).
    return ct.ss(A0, R[:, [j]], -e, 0.0)


def root_locus(
    params: PlantParams,
    gains: GainsLike,
    *,
    region: int = 1,
    gain: Literal["kp", "kv"] = "kp",
    values: NDArray[np.float64] | None = None,
) -> RootLocus:
    r"""Roots of eq. (23) for subsystem ``region`` while ``gain`` sweeps ``values``.

    Parameters
    ----------
    params : PlantParams
    gains : GainsLike
        Gains held fixed (the varied one is replaced by each value).
    region : int
        1 (``A1``) or 2 (``A2``).
    gain : {"kp", "kv"}
        Which gain varies.
    values : ndarray, optional
        Gain values; by default 400 log-spaced values over four decades around the current one.

    Returns
    -------
    RootLocus

    Examples
    --------
    >>> g = PDGains(kp=3e-3, kv=0.24)
    >>> rl = root_locus(PlantParams(), g, values=np.array([3e-3]))
    >>> A1, _ = closed_loop_matrices(PlantParams(), g)
    >>> bool(np.allclose(np.sort_complex(rl.poles[0]), np.sort_complex(np.linalg.eigvals(A1))))
    True
    """
    import control as ct

    g = PDGains.of(gains)
    current = getattr(g, gain)
    if values is None:
        values = np.geomspace(current / 100.0, current * 100.0, 400)
    values = np.asarray(values, dtype=np.float64)
    data = ct.root_locus_map(loop_transfer(params, g, region, gain), values)
    return RootLocus(region, gain, values, np.asarray(data.loci))
