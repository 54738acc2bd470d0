r"""Switched discrete-time LQR on the signed excitation ``w = u1 - u2``.

Linearised at the origin (eq. 22 with the PD replaced by full-state feedback) only differences
matter: with ``s = F1 - F2``, ``d = a1 - a2`` and ``w = u1 - u2`` the difference state
``z = (x̃1, x2, s, d)`` obeys the same LTI system in both switching regions,

.. math::

    \dot{\tilde x}_1 = -x_2, \quad
    \dot x_2 = (s - F_v x_2)/M, \quad
    \dot s = 2k\,x_2 - b\,s + g\,d, \quad
    \dot d = c_3 w - c_1 d,

while the sums ``F1 + F2``, ``a1 + a2`` decay on their own (eq. 14 at ``u = 0``). For two
different muscles ``k``, ``b``, ``g``, ``c1``, ``c3`` are the averages of the two (exact for the
paper's identical pair). The model is discretised with a zero-order hold at the control period
``h`` (:func:`difference_model`), the gain ``K`` solves the discrete algebraic Riccati equation
for the stage cost ``zᵀQz + R w²`` and the controller applies

.. math::

    w = -K z, \qquad u_1 = \mathrm{clip}(w, 0, 1), \qquad u_2 = \mathrm{clip}(-w, 0, 1),

which switches between the actuators on the sign of ``w`` as eqs. (16)-(17) do on the sign of
the PD. The discretisation and the Riccati solve happen once at construction, in
:mod:`mt_gym.portable` arithmetic (the same gains on every CPU); :meth:`SwitchedLQR.predict` is
one matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from ..checks import require_non_negative, require_positive
from ..plant import PlantParams
from ..task import observation_scale
from .base import ControlPeriodMismatchWarning, StateFeedback, split_signed, warn_unless_period

__all__ = ["ControlPeriodMismatchWarning", "DIFFERENCE_MAP", "LQRWeights", "SwitchedLQR",
           "difference_model", "lqr_gain"]

#: Rows map ``(x̃1, x2, F1, F2, a1, a2)`` to ``z = (x̃1, x2, F1 - F2, a1 - a2)``.
DIFFERENCE_MAP = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, -1.0],
    ]
)


def difference_coordinates(state: ArrayLike) -> NDArray[np.float64]:
    """``z = (x̃1 [m], x2 [m/s], F1 - F2 [N], a1 - a2)`` of a physical state, batched."""
    x = np.asarray(state, dtype=np.float64)
    # each entry one IEEE difference (a BLAS product would round by the CPU's kernel)
    return np.stack((x[..., 0], x[..., 1], x[..., 2] - x[..., 3], x[..., 4] - x[..., 5]), axis=-1)


def difference_model(
    params: PlantParams, control_dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Zero-order-hold discretisation of the difference system of the module docstring.

    .. math:: \begin{bmatrix} A_d & B_d \\ 0 & 1 \end{bmatrix}
              = \exp\Big(h \begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix}\Big)

    Parameters
    ----------
    params : PlantParams
    control_dt : float
        ``h`` [s], positive.

    Returns
    -------
    Ad : ndarray, shape (4, 4)
    Bd : ndarray, shape (4, 1)
        ``z_{k+1} = Ad z_k + Bd w_k`` near the origin.

    Examples
    --------
    >>> Ad, Bd = difference_model(PlantParams(), 0.01)
    >>> round(float(np.abs(np.linalg.eigvals(Ad)).max()), 4)  # exp(19.24 * 0.01)
    1.2121
    """
    require_positive("control_dt", control_dt)
    m1, m2 = params.muscle1, params.muscle2
    k = m1.stiffness + m2.stiffness
    b = 0.5 * (m1.force_decay_rate + m2.force_decay_rate)
    g = 0.5 * (m1.force_rate_per_activation + m2.force_rate_per_activation)
    c1 = 0.5 * (m1.c1 + m2.c1)
    c3 = 0.5 * (m1.c3 + m2.c3)
    M, Fv = params.mass, params.viscosity
    aug = np.zeros((5, 5))
    aug[:4, :4] = [
        [0.0, -1.0, 0.0, 0.0],
        [0.0, -Fv / M, 1.0 / M, 0.0],
        [0.0, k, -b, g],
        [0.0, 0.0, 0.0, -c1],
    ]
    aug[3, 4] = c3
    E = portable.expm(aug * control_dt)
    return E[:4, :4], E[:4, 4:]


@dataclass(frozen=True)
class LQRWeights:
    r"""Weights of the LQR stage cost, on states normalised to O(1).

    .. math::

        z^\top Q z + R w^2 = q_e \Big(\frac{\tilde x_1}{e_s}\Big)^2
            + q_v \Big(\frac{x_2}{1\,\mathrm{m/s}}\Big)^2
            + q_F \Big(\frac{F_1 - F_2}{F_0^M}\Big)^2 + q_a (a_1 - a_2)^2 + r\, w^2,

    with ``e_s`` the error scale of the observation (0.13515 m by default) and ``F0M`` the mean
    maximum isometric force. With ``q_v = q_F = q_a = 0`` and ``r = ρ`` this is, near the
    origin, the benchmark cost :class:`mt_gym.cost.BenchmarkCost`; that "matched" design is
    the most aggressive and diverges from rest errors of a few centimetres, which is why the
    defaults add velocity damping and a larger ``r`` (``baselines/tune_lqr.py``).

    Parameters
    ----------
    error, velocity, force, activation : float
        ``q_e``, ``q_v``, ``q_F``, ``q_a`` [-], non-negative.
    effort : float
        ``r`` [-], positive.
    """

    error: float = 1.0
    velocity: float = 0.316228
    force: float = 0.0
    activation: float = 0.0
    effort: float = 0.464159

    def __post_init__(self) -> None:
        for f in fields(self):
            check = require_positive if f.name == "effort" else require_non_negative
            check(f"LQRWeights.{f.name}", getattr(self, f.name))

    def matrices(self, params: PlantParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``Q`` (4x4) and ``R`` (1x1) in physical units of ``z`` and ``w``."""
        scale = observation_scale(params)
        f0 = 0.5 * (scale[2] + scale[3])
        Q = np.diag(
            [
                self.error / scale[0] ** 2,
                self.velocity / scale[1] ** 2,
                self.force / f0**2,
                self.activation,
            ]
        )
        return Q, np.array([[self.effort]])


def lqr_gain(
    params: PlantParams, control_dt: float, weights: LQRWeights
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Discrete LQR gain on the difference model.

    .. math:: K = (R + B_d^\top P B_d)^{-1} B_d^\top P A_d, \qquad
              P = A_d^\top P A_d - A_d^\top P B_d K + Q.

    Returns
    -------
    K : ndarray, shape (1, 4)
        Gain in physical units (``w`` per unit of ``z``).
    P : ndarray, shape (4, 4)
        Stabilising solution of the Riccati equation.

    Raises
    ------
    ValueError
        If the Riccati equation has no stabilising solution for these weights (for instance
        ``q_e = 0``, which leaves the error mode undetectable).
    """
    Ad, Bd = difference_model(params, control_dt)
    Q, R = weights.matrices(params)
    try:
        P = portable.dare(Ad, Bd, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"no stabilising LQR solution for {weights}: {exc}") from None
    BP = portable.matmul(Bd.T, P)
    K = portable.solve(R + portable.matmul(BP, Bd), portable.matmul(BP, Ad))
    if np.abs(np.linalg.eigvals(Ad - Bd @ K)).max() >= 1.0:
        raise ValueError(f"the LQR solution for {weights} does not stabilise the model")
    return K, P


@dataclass(frozen=True)
class SwitchedLQR(StateFeedback):
    r"""Switched full-state feedback on the signed excitation (module docstring).

    The default weights are the result of the search in ``baselines/tune_lqr.py`` (see
    ``results/lqr/tune_lqr.md``): the lowest mean benchmark cost over rest starts in the env's
    start range among the weights whose closed loop converges from each of the search's 54 rest
    starts probed over the feasible range (``|x̃1(0)|`` from 5.0 mm to 135.1 mm).

    Parameters
    ----------
    weights : LQRWeights
        Stage-cost weights of the design.
    control_dt : float
        Control period ``h`` [s] of the design; the gain is meant for this period only.
    params : PlantParams
        Plant of the design, whose observation scaling :meth:`predict` inverts.

    Attributes
    ----------
    gain : ndarray, shape (1, 4)
        ``K``, in physical units of ``z = (x̃1 [m], x2 [m/s], F1 - F2 [N], a1 - a2)``.

    Examples
    --------
    >>> lqr = SwitchedLQR()
    >>> bool(np.abs(lqr.closed_loop_eigenvalues()).max() < 1.0)
    True
    >>> u = lqr.excitation([0.05, 0, 0, 0, 0, 0])
    >>> bool(u[0] > 0.0 and u[1] == 0.0)
    True
    """

    weights: LQRWeights = field(default_factory=LQRWeights)
    control_dt: float = 0.01
    params: PlantParams = field(default_factory=PlantParams)
    gain: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.weights, LQRWeights):
            raise ValueError(f"SwitchedLQR.weights must be LQRWeights, got {self.weights!r}")
        if not isinstance(self.params, PlantParams):
            raise ValueError(f"SwitchedLQR.params must be PlantParams, got {self.params!r}")
        object.__setattr__(self, "control_dt",
                           require_positive("SwitchedLQR.control_dt", self.control_dt))
        K, _ = lqr_gain(self.params, self.control_dt, self.weights)
        K.setflags(write=False)
        object.__setattr__(self, "gain", K)

    def signed_excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """``w = -K z`` for physical states, batched: (..., 6) -> (...)."""
        return -portable.dot(difference_coordinates(state), self.gain[0])

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """``(clip(w, 0, 1), clip(-w, 0, 1))`` for physical states, batched: (..., 6) -> (..., 2)."""
        return split_signed(self.signed_excitation(state))

    def closed_loop_eigenvalues(self) -> NDArray[np.floating[Any] | np.complexfloating[Any, Any]]:
        """Eigenvalues of ``Ad - Bd K`` (discrete time, unsaturated) of the difference model (a
        real array when all are real, as :func:`numpy.linalg.eigvals`)."""
        Ad, Bd = difference_model(self.params, self.control_dt)
        return np.linalg.eigvals(Ad - Bd @ self.gain)

    def check_control_period(self, control_dt: float) -> None:
        """Warn with :class:`ControlPeriodMismatchWarning` unless ``control_dt`` is the design
        period :attr:`control_dt` (up to round-off)."""
        warn_unless_period(f"SwitchedLQR was designed for a control period of {self.control_dt} s",
                           self.control_dt, control_dt,
                           f"; create it with SwitchedLQR(control_dt={control_dt})")
