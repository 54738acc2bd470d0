r"""The open-loop vector field of eq. (14) and its constant-matrix parts.

State, in the paper's order and SI units:

=====  ===========================  ======
index  meaning                      unit
=====  ===========================  ======
0      ``x̃1 = xd - x1``, error       m
1      ``x2 = ẋ1``, velocity          m/s
2      ``x3 = F1T``, tendon force 1  N
3      ``x4 = F2T``, tendon force 2  N
4      ``x5 = a1``, activation 1     \-
5      ``x6 = a2``, activation 2     \-
=====  ===========================  ======

Eq. (14), with ``k = 30 F0M/LsT``, ``b = 30 Vm/LsT``, ``g = 30 F0M Vm/LsT`` per muscle:

.. math::

    \dot{\tilde x}_1 &= -x_2 \\
    \dot x_2 &= (x_3 - x_4 - F_v x_2)/M \\
    \dot x_3 &= k_1 x_2 + g_1 x_5 - b_1 x_3 \\
    \dot x_4 &= -k_2 x_2 + g_2 x_6 - b_2 x_4 \\
    \dot x_5 &= (c_{31} - c_{21} x_5) u_1 - c_{11} x_5 \\
    \dot x_6 &= (c_{32} - c_{22} x_6) u_2 - c_{12} x_6

The plant is kept exactly as written. With the net force ``F1 - F2`` of eq. (8) and the sign of
``V^MT`` in eq. (6), the tendons act on the mass as a negative damper of about
``2k/b ≈ 75 N s/m`` against ``Fv = 1``: open loop (``u = 0``) the plant has an eigenvalue near
``+19.2 1/s``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import PlantParams

__all__ = ["STATE_NAMES", "STATE_UNITS", "activation_rates", "dynamics"]

#: Names of the six state entries ``x = (x̃1, x2, F1T, F2T, a1, a2)``, in order.
STATE_NAMES = ("error", "velocity", "force1", "force2", "activation1", "activation2")
#: Units of the six state entries.
STATE_UNITS = ("m", "m/s", "N", "N", "1", "1")


def mechanical_matrices(params: PlantParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The constant linear part of eq. (14) for ``(x̃1, x2, F1, F2)`` driven by ``(a1, a2)``.

    ``params`` may also hold arrays of shape (n,) (:func:`~mt_gym.plant.params.plant_columns`,
    many plants at once): the matrices then have a leading axis n, each entry computed as for
    one plant.

    Returns
    -------
    A : ndarray, shape (4, 4) or (n, 4, 4)
        ``d(x̃1, x2, F1, F2)/dt = A (x̃1, x2, F1, F2) + B (a1, a2)``, units of 1/s mixed with N, m.
    B : ndarray, shape (4, 2) or (n, 4, 2)
        Activation-to-force-rate gains ``g1``, ``g2`` [N/s].

    Examples
    --------
    >>> A, B = mechanical_matrices(PlantParams())
    >>> bool(np.isclose(np.linalg.eigvals(A).real.max(), 19.2366, atol=1e-4))
    True
    """
    m1, m2 = params.muscle1, params.muscle2
    M, Fv = params.mass, params.viscosity
    shape = np.shape(M)
    A = np.zeros(shape + (4, 4))
    A[..., 0, 1] = -1.0
    A[..., 1, 1] = -Fv / M
    A[..., 1, 2] = 1.0 / M
    A[..., 1, 3] = -1.0 / M
    A[..., 2, 1] = m1.stiffness
    A[..., 2, 2] = -m1.force_decay_rate
    A[..., 3, 1] = -m2.stiffness
    A[..., 3, 3] = -m2.force_decay_rate
    B = np.zeros(shape + (4, 2))
    B[..., 2, 0] = m1.force_rate_per_activation
    B[..., 3, 1] = m2.force_rate_per_activation
    return A, B


def activation_rates(params: PlantParams) -> tuple[NDArray[np.float64], ...]:
    """Per-muscle ``(c1, c2, c3)`` of eq. (14) as arrays of shape (2,) [1/s], or (n, 2) for
    array-valued ``params`` (as :func:`mechanical_matrices`)."""
    m1, m2 = params.muscle1, params.muscle2
    return (
        np.stack((m1.c1, m2.c1), axis=-1),
        np.stack((m1.c2, m2.c2), axis=-1),
        np.stack((m1.c3, m2.c3), axis=-1),
    )


def dynamics(x: ArrayLike, u: ArrayLike, params: PlantParams) -> NDArray[np.float64]:
    """Right-hand side of eq. (14), ``ẋ = f(x, u)``, batched over leading axes.

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State ``(x̃1 [m], x2 [m/s], F1T [N], F2T [N], a1, a2)``.
    u : array_like, shape (..., 2)
        Neural excitations ``(u1, u2)``, used as given (no clipping).
    params : PlantParams

    Returns
    -------
    ndarray, shape broadcast(x, u)[..., 6]
        Time derivative in SI units per second.

    Examples
    --------
    At rest, full excitation of muscle 1 only raises its activation, at ``c3 = 1/τact``:

    >>> xdot = dynamics([0.05, 0, 0, 0, 0, 0], [1.0, 0.0], PlantParams())
    >>> round(float(xdot[4]), 4), bool(np.all(xdot[[0, 1, 2, 3, 5]] == 0))
    (66.6667, True)
    """
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    x = np.broadcast_to(x, batch + (6,))
    u = np.broadcast_to(u, batch + (2,))
    A, B = mechanical_matrices(params)
    c1, c2, c3 = activation_rates(params)
    mech = x[..., :4] @ A.T + x[..., 4:] @ B.T
    act = (c3 - c2 * x[..., 4:]) * u - c1 * x[..., 4:]
    return np.concatenate((mech, act), axis=-1)
