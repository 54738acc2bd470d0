r"""Exact zero-order-hold step of eq. (14).

With the excitation ``u`` held constant over a step of length ``h``, eq. (14) is affine in the
state. Each activation obeys a scalar linear ODE with rate ``μ = c1 + c2 u`` and fixed point
``a∞ = c3 u / μ``, so

.. math:: a(t) = a_\infty + (a_0 - a_\infty)\, e^{-\mu t},

and the mechanical part ``y = (x̃1, x2, F1, F2)`` is the constant linear system
``ẏ = A y + B a(t)`` driven by that sum of a constant and an exponential. In the eigenbasis
``A = V Λ V^{-1}`` every mode ``ξ_i`` integrates in closed form:

.. math::

    \xi_i(h) = e^{\lambda_i h} \xi_i(0)
        + \sum_j \beta_{ij} \Big[ a_{\infty j}\, h\, \mathrm{exprel}(\lambda_i h)
        + (a_{0j} - a_{\infty j})\, h\, e^{\max(\lambda_i, -\mu_j) h}\,
          \mathrm{exprel}(-|\lambda_i + \mu_j| h) \Big],

with ``β = V^{-1} B`` and ``exprel(z) = (e^z - 1)/z``. Written this way no term overflows and the
formula stays exact when a mode rate meets an activation rate. ``A`` is always diagonalisable with
real eigenvalues for physical parameters: scaling each force by ``sqrt(k M)`` makes its
``(x2, F1, F2)`` block symmetric, and that scaling is used for the eigen-decomposition so that
the eigenvectors are well conditioned.

This is the only integrator of the package: the single env, the vector env and the analysis all
call it. An explicit fixed-step Runge-Kutta would be unstable at 10 ms (tendon poles near
``-1342 1/s``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import exprel

from .dynamics import activation_rates, mechanical_matrices
from .params import PlantParams

__all__ = ["ExactStep", "exact_step", "step"]

_MAX_EIGENVECTOR_CONDITION = 1e8


class ExactStep:
    """Exact zero-order-hold transition ``x(t + h) = Φ_h(x(t), u)`` for fixed params and ``h``.

    The eigen-decomposition and the ``u``-independent factors are computed once here; a call
    costs a handful of vectorised array operations, whatever the batch size.

    Parameters
    ----------
    params : PlantParams
    dt : float
        Hold period ``h`` [s], positive and finite.

    Raises
    ------
    ValueError
        If ``dt`` is not positive and finite, or the parameters make ``A`` defective (a
        measure-zero case: the net mechanical damping exactly zero).
    """

    def __init__(self, params: PlantParams, dt: float) -> None:
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        self.params = params
        self.dt = dt
        A, B = mechanical_matrices(params)
        scale = np.array(
            [
                1.0,
                1.0,
                np.sqrt(params.muscle1.stiffness * params.mass),
                np.sqrt(params.muscle2.stiffness * params.mass),
            ]
        )
        eigvals, W = np.linalg.eig(A * scale[None, :] / scale[:, None])
        if np.abs(eigvals.imag).max() > 1e-9 * np.abs(eigvals).max():
            raise ValueError("mechanical matrix has complex eigenvalues; parameters unphysical")
        W = W.real
        if np.linalg.cond(W) > _MAX_EIGENVECTOR_CONDITION:
            raise ValueError("mechanical matrix is (nearly) defective for these parameters")
        lam = eigvals.real
        V = scale[:, None] * W
        V_inv = np.linalg.inv(W) / scale[None, :]
        self._lam = lam
        self._V_T = np.ascontiguousarray(V.T)
        self._V_inv_T = np.ascontiguousarray(V_inv.T)
        self._beta = V_inv @ B
        self._exp_lam = np.exp(lam * dt)
        self._phi_lam = dt * exprel(lam * dt)
        self._c1, self._c2, self._c3 = activation_rates(params)

    def __call__(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Advance ``x`` by one hold period with excitation ``u`` held constant.

        Parameters
        ----------
        x : array_like, shape (..., 6)
            State in SI units.
        u : array_like, shape (..., 2)
            Excitations; the closed form needs ``c1 + c2 u > 0`` (true on [0, 1]). No clipping.

        Returns
        -------
        ndarray, shape (..., 6)
        """
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        dt = self.dt
        mu = self._c1 + self._c2 * u
        a_inf = self._c3 * u / mu
        a_gap = x[..., 4:] - a_inf
        a_new = a_inf + a_gap * np.exp(-mu * dt)

        lam = self._lam[:, None]
        neg_mu = -mu[..., None, :]
        psi = dt * np.exp(np.maximum(lam, neg_mu) * dt) * exprel(-np.abs(lam - neg_mu) * dt)
        drive = a_inf[..., None, :] * self._phi_lam[:, None] + a_gap[..., None, :] * psi
        # einsum rather than matmul: BLAS may round a row differently depending on the batch size,
        # and sub-env i of the vector env must reproduce the single env bit for bit.
        modes = self._exp_lam * np.einsum("...i,ij->...j", x[..., :4], self._V_inv_T)
        modes += (self._beta * drive).sum(axis=-1)
        return np.concatenate((np.einsum("...i,ij->...j", modes, self._V_T), a_new), axis=-1)


@lru_cache(maxsize=128)
def exact_step(params: PlantParams, dt: float) -> ExactStep:
    """The cached :class:`ExactStep` for ``(params, dt)``."""
    return ExactStep(params, dt)


def step(x: ArrayLike, u: ArrayLike, dt: float, params: PlantParams) -> NDArray[np.float64]:
    """Exact zero-order-hold step of eq. (14), batched over leading axes.

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State ``(x̃1 [m], x2 [m/s], F1T [N], F2T [N], a1, a2)``.
    u : array_like, shape (..., 2)
        Excitations held constant over the step.
    dt : float
        Step length [s].
    params : PlantParams

    Returns
    -------
    ndarray, shape (..., 6)
        The state after ``dt``, exact to round-off.

    Examples
    --------
    Activations follow their closed form:

    >>> p = PlantParams()
    >>> x = step([0.0, 0, 0, 0, 0, 0], [1.0, 0.0], 0.01, p)
    >>> bool(np.isclose(x[4], 1 - np.exp(-p.muscle1.c3 * 0.01)))
    True
    """
    return exact_step(params, float(dt))(x, u)
