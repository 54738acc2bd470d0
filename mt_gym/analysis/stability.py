r"""Gains, the linearised switched closed loop of eq. (22), and Hurwitz tests, eq. (24)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import require_positive_fields
from ..plant import PlantParams, pd_linearization

__all__ = [
    "GainsLike",
    "PDGains",
    "closed_loop_matrices",
    "spectral_abscissa",
    "decay_rate",
    "is_hurwitz",
    "DIFFERENCE_SUM_MAP",
    "difference_form",
    "reduced_model",
    "slow_poles",
]

#: Rows map ``x = (x̃1, x2, F1, F2, a1, a2)`` to ``(x̃1, x2, F1 - F2, a1 - a2, F1 + F2, a1 + a2)``:
#: the difference coordinates of the switched loop, then the sums.
DIFFERENCE_SUM_MAP = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, -1.0],
        [0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, 1.0],
    ]
)


class GainsLike(Protocol):
    """Anything carrying the four gains of eqs. (15)-(17), e.g. :class:`PDGains` or
    :class:`mt_gym.controllers.SwitchedTanhPD`. The gains are only read (read-only
    members), so frozen dataclasses qualify."""

    @property
    def kp(self) -> float: ...
    @property
    def kv(self) -> float: ...
    @property
    def mu1(self) -> float: ...
    @property
    def mu2(self) -> float: ...


@dataclass(frozen=True)
class PDGains:
    """The gains of the switched tanh-PD, eqs. (15)-(17), without a default: ``kp`` [1/m],
    ``kv`` [s/m], ``mu1``, ``mu2`` [-] as in :class:`mt_gym.controllers.SwitchedTanhPD`, whose
    gains :meth:`of` copies.

    Raises
    ------
    ValueError
        If a gain is not positive and finite; the message names the field.

    Examples
    --------
    >>> PDGains(kp=0.01, kv=0.25).mu1
    1.0
    >>> PDGains(kp=-1.0, kv=0.25)
    Traceback (most recent call last):
    ...
    ValueError: PDGains.kp must be positive and finite, got -1.0
    """

    kp: float
    kv: float
    mu1: float = 1.0
    mu2: float = 1.0

    def __post_init__(self) -> None:
        require_positive_fields(self)

    @classmethod
    def of(cls, gains: GainsLike) -> PDGains:
        """The four gains of any :class:`GainsLike` object, validated."""
        return cls(kp=gains.kp, kv=gains.kv, mu1=gains.mu1, mu2=gains.mu2)


def closed_loop_matrices(
    params: PlantParams, gains: GainsLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""``A1``, ``A2`` of eq. (22), the switched loop (18) linearised at the origin.

    .. math::

        \dot x = \begin{cases} A_1 x & PD \ge 0 \\ A_2 x & PD < 0 \end{cases}, \qquad
        A_1 = J + c_{31}\mu_1 e_5 (k_p, -k_v, 0, 0, 0, 0), \quad
        A_2 = J - c_{32}\mu_2 e_6 (k_p, -k_v, 0, 0, 0, 0),

    with ``J`` the Jacobian of eq. (14) at ``x = 0, u = 0``.

    Parameters
    ----------
    params : PlantParams
    gains : GainsLike
        ``kp`` [1/m], ``kv`` [s/m], ``mu1``, ``mu2`` [-].

    Returns
    -------
    A1, A2 : ndarray, shape (6, 6)
        Rates in 1/s (mixed with N, m by the state units).

    Examples
    --------
    >>> A1, A2 = closed_loop_matrices(PlantParams(), PDGains(kp=0.003, kv=0.24))
    >>> A1[4, :2].round(4).tolist(), A2[5, :2].round(4).tolist()
    ([0.2, -16.0], [-0.2, 16.0])
    """
    g = PDGains.of(gains)
    return pd_linearization(params, kp=g.kp, kv=g.kv, mu1=g.mu1, mu2=g.mu2)


def _as_matrices(As: ArrayLike | Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
    arr = np.asarray(As, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
        raise ValueError(f"expected a square matrix or a stack of them, got shape {arr.shape}")
    return list(arr)


def spectral_abscissa(As: ArrayLike | Sequence[ArrayLike]) -> float:
    r"""Largest real part of the eigenvalues of one matrix or of several, eq. (24) [1/s].

    .. math:: \alpha(A_1, \dots, A_N) = \max_i \max_j \Re\,\lambda_j(A_i)

    Examples
    --------
    >>> spectral_abscissa([[[-1.0, 5.0], [0.0, -2.0]], [[-3.0, 0.0], [0.0, -0.5]]])
    -0.5
    """
    return float(max(np.linalg.eigvals(A).real.max() for A in _as_matrices(As)))


def decay_rate(As: ArrayLike | Sequence[ArrayLike]) -> float:
    """Worst-case exponential decay rate ``-spectral_abscissa(As)`` [1/s]; positive if Hurwitz."""
    return -spectral_abscissa(As)


def is_hurwitz(As: ArrayLike | Sequence[ArrayLike], margin: float = 0.0) -> bool:
    """True if every eigenvalue of every matrix has real part below ``-margin`` [1/s], eq. (24).

    Examples
    --------
    >>> is_hurwitz([[0.0, 1.0], [-1.0, -0.1]])
    True
    >>> is_hurwitz([[0.0, 1.0], [-1.0, 0.1]])
    False
    """
    return spectral_abscissa(As) < -margin



def difference_form(A: ArrayLike) -> NDArray[np.float64]:
    r"""``T A T^{-1}`` with ``T`` = :data:`DIFFERENCE_SUM_MAP`: a matrix of eq. (22) in the
    coordinates (differences ``z``, sums ``σ``).

    For identical actuators and ``μ1 = μ2`` both ``A1`` and ``A2`` take the block-triangular form

    .. math:: T A_i T^{-1} = \begin{bmatrix} A_z & 0 \\ \pm C & A_\sigma \end{bmatrix},

    with the same ``A_z`` (``u1 - u2 = μ PD`` in both regions) and the same ``A_σ`` (the sums
    decay on their own, at ``c1`` and ``b``); only the sign of the coupling into the sums
    changes with the region.

    Examples
    --------
    >>> A1, A2 = closed_loop_matrices(PlantParams(), PDGains(kp=3e-3, kv=0.24))
    >>> Z1, Z2 = difference_form(A1), difference_form(A2)
    >>> bool(np.allclose(Z1[:4, :4], Z2[:4, :4]) and np.allclose(Z1[:4, 4:], 0.0))
    True
    """
    T = DIFFERENCE_SUM_MAP
    return T @ np.asarray(A, dtype=np.float64) @ np.linalg.inv(T)


def reduced_model(params: PlantParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""The 4-state difference model of eq. (14) at the origin, ``ż = A_z z + b w``.

    ``z = (x̃1, x2, F1 - F2, a1 - a2)`` and ``w = u1 - u2``, obtained from the Jacobians of eq.
    (14) by :data:`DIFFERENCE_SUM_MAP` (exact for identical actuators). Any feedback
    ``w = -K z`` on it, the PD's ``K = -μ (kp, -kv, 0, 0)`` included, is eq. (22)'s difference
    block.

    Returns
    -------
    A : ndarray, shape (4, 4)
    b : ndarray, shape (4,)
    """
    from ..plant import jacobian

    Jx, Ju = jacobian(np.zeros(6), np.zeros(2), params)
    T = DIFFERENCE_SUM_MAP
    full = T @ Jx @ np.linalg.inv(T)
    return full[:4, :4], (T @ Ju[:, 0])[:4]


def slow_poles(params: PlantParams, gains: GainsLike
               ) -> NDArray[np.floating[Any] | np.complexfloating[Any, Any]]:
    """The three eigenvalues of ``A1`` nearest the imaginary axis [1/s], sorted by real part
    (a real array when all six are real, as :func:`numpy.linalg.eigvals`).

    The other three are fast (about ``-20``, ``-1342.6`` and ``-1362``) and nearly gain-free:
    ``trace A1`` does not depend on the gains, so the slow poles sum to nearly the same number
    whatever the gains.
    """
    eigs = np.linalg.eigvals(closed_loop_matrices(params, gains)[0])
    return eigs[np.argsort(eigs.real)][-3:]
