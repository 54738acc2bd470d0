r"""The paper's lengths read in centimetres: no PD gains stabilise eq. (22), full-state feedback can.

The paper prints ``L0M = 0.2703`` and ``LsT = 0.0604`` in "cm"; :mod:`mt_gym.plant.params`
uses the numbers in metres. Read literally the tendons are 100 times stiffer. Then the
closed-loop characteristic polynomial of the 4-state difference block of eq. (22)
(:func:`~mt_gym.analysis.stability.reduced_model` with ``w = μ (kp x̃1 - kv x2)``),

.. math::

    \det(\lambda I - A_z - b\,\mu (k_p, -k_v, 0, 0))
    = \lambda^4 + a_3 \lambda^3 + a_2 \lambda^2 + (a_1 + \mu k_v c)\,\lambda + \mu k_p c,

has two coefficients ``a_3``, ``a_2`` that no PD gain reaches (the PD acts on ``x̃1`` and
``x2`` only, at the end of the chain ``d → s → x2 → x̃1``), and ``a_2 < 0`` when read in cm: a
polynomial with a negative coefficient has a root in the right half-plane, whatever ``kp`` and
``kv`` (of any sign). The sums of the two actuators contribute only the stable factor
``(λ + c1)(λ + b)``. The reduced model is nonetheless controllable from ``w``, so full-state
feedback on ``(x̃1, x2, F1 - F2, a1 - a2)`` can stabilise it: :func:`centimetre_reading` places
the closed-loop poles at ``-1, -2, -3, -4`` 1/s. The cm reading is not unstabilisable; it is
beyond the reach of a PD.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.signal import place_poles

from ..plant import MusculotendonParams, PlantParams
from .lyapunov import balancing_scale
from .stability import reduced_model

__all__ = ["CentimetreReading", "PLACED_POLES", "centimetre_params", "centimetre_reading",
           "pd_polynomial"]

#: Closed-loop poles [1/s] that full-state feedback is asked to place for the cm reading.
PLACED_POLES = (-1.0, -2.0, -3.0, -4.0)


def centimetre_params(params: PlantParams | None = None) -> PlantParams:
    """``params`` with both actuators' ``L0M`` and ``LsT`` divided by 100 (the literal reading),
    with the default geometry for those lengths."""
    params = PlantParams() if params is None else params

    def cm(m: MusculotendonParams) -> MusculotendonParams:
        return replace(m, optimal_fiber_length=m.optimal_fiber_length / 100.0,
                       tendon_slack_length=m.tendon_slack_length / 100.0)

    # The default geometry (xd = L0M + LsT) follows the lengths; the linearisation at the
    # target does not depend on it.
    return replace(params, muscle1=cm(params.muscle1), muscle2=cm(params.muscle2), length=None,
                   target=None)


def pd_polynomial(params: PlantParams) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                NDArray[np.float64]]:
    r"""Coefficients of the closed-loop characteristic polynomial of the difference block as an
    affine function of the gains: ``p(kp, kv) = p0 + μkp · p_kp + μkv · p_kv``.

    Each is an array of the 5 coefficients, highest power first (``numpy.poly`` order). The
    polynomial is affine in the gains because the PD enters ``A_z`` as a rank-one term.

    Examples
    --------
    >>> p0, pkp, pkv = pd_polynomial(PlantParams())
    >>> bool(p0[0] == 1.0 and pkp[-1] > 0 and pkv[-2] > 0)
    True
    """
    A, b = reduced_model(params)

    def poly(kp: float, kv: float) -> NDArray[np.float64]:
        return np.real(np.poly(A + np.outer(b, [kp, -kv, 0.0, 0.0])))

    p0 = poly(0.0, 0.0)
    return p0, poly(1.0, 0.0) - p0, poly(0.0, 1.0) - p0


@dataclass(frozen=True)
class CentimetreReading:
    """Result of :func:`centimetre_reading`.

    Attributes
    ----------
    coefficients : ndarray, shape (5,)
        Gain-free part ``p0`` of the closed-loop polynomial, cm reading (highest power first).
    gain_free : ndarray of bool, shape (5,)
        Which coefficients no PD gain changes.
    negative_gain_free : float
        The most negative gain-free coefficient, cm reading (``λ²``: [1/s²]).
    metre_coefficient : float
        The same coefficient read in metres, as the package does.
    controllability_rank : int
        Rank of the controllability matrix of ``(A_z, b)``, cm reading (4: controllable).
    controllability_sv_ratio : float
        Its smallest over its largest singular value after diagonal balancing and scaling time
        by the fastest pole [-] (round-off is about 1e-16).
    open_loop_abscissa : float
        Largest real part of the eigenvalues of ``A_z``, cm reading [1/s].
    placed_poles : ndarray, shape (4,)
        Eigenvalues of ``A_z - b K`` [1/s], ascending real parts, for the full-state gain
        ``K`` that :func:`scipy.signal.place_poles` computes for :data:`PLACED_POLES`.
    """

    coefficients: NDArray[np.float64]
    gain_free: NDArray[np.bool_]
    negative_gain_free: float
    metre_coefficient: float
    controllability_rank: int
    controllability_sv_ratio: float
    open_loop_abscissa: float
    placed_poles: NDArray[np.complex128]


def centimetre_reading(params: PlantParams | None = None) -> CentimetreReading:
    """Check the cm reading of the paper's lengths (module docstring).

    Returns
    -------
    CentimetreReading
    """
    params = PlantParams() if params is None else params
    literal = centimetre_params(params)
    p0, pkp, pkv = pd_polynomial(literal)
    scale = np.abs(p0) + np.abs(pkp) + np.abs(pkv)
    free = (np.abs(pkp) <= 1e-9 * scale) & (np.abs(pkv) <= 1e-9 * scale)
    k = int(np.argmin(np.where(free, p0, np.inf)))
    metre = pd_polynomial(params)[0][k]
    A, b = reduced_model(literal)
    D = balancing_scale([A])
    # Balance the states and measure time in units of the fastest pole, so that the powers of
    # A in the controllability matrix stay O(1).
    rate = float(np.abs(np.linalg.eigvals(A)).max())
    At, bt = A * D[None, :] / D[:, None] / rate, b / D / rate
    ctrb = np.column_stack([np.linalg.matrix_power(At, j) @ bt for j in range(4)])
    sv = np.linalg.svd(ctrb, compute_uv=False)
    rank = int(np.linalg.matrix_rank(ctrb))
    K = place_poles(A * D[None, :] / D[:, None], (b / D)[:, None],
                    PLACED_POLES).gain_matrix / D[None, :]
    poles = np.linalg.eigvals(A - b[:, None] @ K)
    return CentimetreReading(p0, free, float(p0[k]), float(metre), rank, float(sv[-1] / sv[0]),
                             float(np.linalg.eigvals(A).real.max()),
                             poles[np.argsort(poles.real)])
