r"""Exact zero-order-hold step of eq. (14).

With the excitation ``u`` held constant over a step of length ``h``, eq. (14) is affine in the
state. Each activation obeys a scalar linear ODE with rate ``μ = c1 + c2 u`` and fixed point
``a∞ = c3 u / μ``, so

.. math:: a(t) = a_\infty + (a_0 - a_\infty)\, e^{-\mu t},

and the mechanical part ``y = (x̃1, x2, F1, F2)`` is the constant linear system
``ẏ = A y + B a(t)`` driven by that sum of a constant and an exponential. In the eigenbasis
``A = V Λ V^{-1}``, with ``β = V^{-1} B``, every mode integrates in closed form, and back in the
original coordinates

.. math::

    y(h) = A_d\, y(0) + C_\varphi\, a_\infty
        + \sum_j (a_{0j} - a_{\infty j})\, W_j\, \psi_j,
    \qquad \psi_{ji} = \int_0^h e^{\lambda_i (h - s)} e^{-\mu_j s}\, ds
                     = \frac{e^{\lambda_i h} - e^{-\mu_j h}}{\lambda_i + \mu_j},

with the constant matrices ``A_d = V e^{Λh} V^{-1}``,
``C_φ = V diag(h exprel(λ h)) β`` and ``W_j = V diag(β_{:j})`` (``exprel(z) = (e^z - 1)/z``).
Only ``e^{-μ_j h}`` and the eight ``ψ_{ji}`` depend on ``u``. Where a mode rate can come close to
an activation rate for some ``u ∈ [0, 1]`` (never for the paper's values), the divided
difference is replaced by its cancellation-free form
``h e^{\max(λ_i, -μ_j) h} exprel(-|λ_i + μ_j| h)``.

``A`` is always diagonalisable with real eigenvalues for physical parameters: scaling each force
by ``sqrt(k M)`` makes its ``(x2, F1, F2)`` block symmetric, and that scaling is used for the
eigen-decomposition so that the eigenvectors are well conditioned.

:class:`ExactStep` is the only integrator of the package: the single env, the vector env, the
analysis and the optimal-control transcription all use its constants, which are computed in
:mod:`mt_gym.portable` arithmetic (the same bits on every CPU). Its entry points:

* :meth:`ExactStep.advance_columns`, states as the columns of a (6, n) array: the step the envs
  take (the single env is the vector env's one-column case), which the compiled kernel
  (:mod:`mt_gym.plant.compiled`) evaluates operation for operation alike;
* :meth:`ExactStep.__call__`, states as rows (..., 6), for the analysis, the optimal-control
  problem and the controllers' predictors, which hold trajectories so: a reshape around
  :meth:`~ExactStep.advance_columns`;
* :func:`exact_step`, the cached :class:`ExactStep` of ``(params, dt)``, so that every user of
  one plant shares one set of constants (and the kernel's packed copy of them).

``tests/test_zoh.py`` checks them against scipy's Radau. An explicit fixed-step Runge-Kutta
would be unstable at 10 ms (tendon poles near ``-1342 1/s``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from ..checks import require_positive
from .dynamics import activation_rates, mechanical_matrices
from .params import PlantParams

__all__ = ["EXPREL_SERIES", "SERIES_BELOW", "ExactStep", "StepConstants", "exact_step"]

_MAX_EIGENVECTOR_CONDITION = 1e8
#: Largest growth ``e^{λ_max h}`` of the unstable mode over one period: past it an error of one
#: ulp in the state becomes more than 1e-8 of it within a step, so the step is still exact in
#: form but no longer meaningful in float64 (with the paper's values, ``h`` up to 0.9575 s).
_MAX_GROWTH_PER_PERIOD = 1e8
#: Smallest ``|λ + μ| h`` for which the plain divided difference ``ψ`` loses no more than
#: ``eps / 1e-3 ≈ 2e-13`` relative accuracy.
_DIVIDED_DIFFERENCE_MARGIN = 1e-3
#: ``|λ + μ| h`` below which the compiled kernel (and :func:`advance_columns`) evaluates ``ψ``
#: by its series: the divided difference loses up to 1e-15 relative accuracy there.
SERIES_BELOW = 0.1
#: 1/11!, 1/10!, ..., 1/2!, 1: ``exprel``'s Taylor coefficients, as the kernel writes them.
EXPREL_SERIES = (1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
                 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0)


class StepConstants:
    """The constants of :class:`ExactStep` for one plant, or for n plants at once.

    ``StepConstants.of(params, dt)`` computes them from a :class:`PlantParams`, or from
    :func:`~mt_gym.plant.params.plant_columns` (array-valued fields of shape (n,)): then every
    attribute has a leading axis n. Every operation is one of :mod:`mt_gym.portable`
    (no LAPACK or BLAS: the eigen-decomposition uses the structure of the scaled matrix,
    :func:`_eig_block_symmetric`), elementwise over the plants, so the constants are the same
    bits on every x86-64 CPU, and a plant's are the same alone as among n. This is the only
    derivation of the exact step's constants, for :class:`ExactStep` and for the domain
    randomisation's many plants (:meth:`StackedExactStep.set_constants
    <mt_gym.plant.stacked.StackedExactStep.set_constants>`), so that the single and the
    vector env agree bit for bit.

    Attributes
    ----------
    eigenvalues : ndarray, shape (..., 4)
    eigenvectors, eigenvectors_inv : ndarray, shape (..., 4, 4)
    modal_input : ndarray, shape (..., 4, 2)
    activation_rates : tuple of ndarray, shape (..., 2)
    exp_lam : ndarray, shape (..., 4)
        ``e^{λ h}``.
    affine_map : ndarray, shape (..., 4, 14)
        ``[A_d | C_φ | W]``.
    force_response : ndarray, shape (..., 4)
    mass : ndarray, shape (...)
    """

    # declared for the type checker; an instance holds those it was given (all from :meth:`of`)
    eigenvalues: NDArray[np.float64]
    eigenvectors: NDArray[np.float64]
    eigenvectors_inv: NDArray[np.float64]
    modal_input: NDArray[np.float64]
    activation_rates: tuple[NDArray[np.float64], ...]
    exp_lam: NDArray[np.float64]
    affine_map: NDArray[np.float64]
    force_response: NDArray[np.float64]
    mass: NDArray[np.float64]

    def __init__(self, **values: object) -> None:
        self.__dict__.update(values)

    @classmethod
    def of(cls, params: PlantParams, dt: float) -> StepConstants:
        """The constants for ``params`` (one plant or :func:`plant_columns`) at period ``dt``.

        Raises
        ------
        ValueError
            As :class:`ExactStep` (for the first plant that fails, with n plants).
        """
        A, B = mechanical_matrices(params)
        k1, k2 = params.muscle1.stiffness, params.muscle2.stiffness
        mass = np.asarray(params.mass, dtype=np.float64)
        one = np.ones_like(mass)
        scale = np.stack((one, one, np.sqrt(k1 * mass), np.sqrt(k2 * mass)), axis=-1)
        scaled = A * scale[..., None, :] / scale[..., :, None]
        lam, W, W_inv = _eig_block_symmetric(scaled)
        # cond_2(W) <= |W|_F |W^-1|_F, which costs next to nothing once W^-1 is known: it
        # settles every physical plant, and only where it does not is the exact condition
        # number (an SVD per plant) computed, so the test is still cond_2(W) <= 1e8. Both
        # only decide; no constant comes from them.
        with np.errstate(invalid="ignore", over="ignore"):
            bound = np.linalg.norm(W, axis=(-2, -1)) * np.linalg.norm(W_inv, axis=(-2, -1))
        if not np.all(np.isfinite(bound)) or not np.all(bound <= _MAX_EIGENVECTOR_CONDITION) \
                and not np.all(np.linalg.cond(W) <= _MAX_EIGENVECTOR_CONDITION):
            raise ValueError(
                "the mechanical matrix of eq. (14) is (nearly) defective for these parameters "
                "(mass, viscosity, F0M, LsT, L0M/τc): its eigenvectors are ill-conditioned, so "
                "no exact step can be computed in float64; use physiological values")
        V = scale[..., :, None] * W
        V_inv = W_inv / scale[..., None, :]
        beta = portable.matmul(V_inv, B)
        exp_lam = portable.exp(lam * dt)
        if not np.all(exp_lam.max(-1) <= _MAX_GROWTH_PER_PERIOD):
            worst = np.unravel_index(np.argmax(exp_lam), exp_lam.shape)[:-1]
            lam_max = float(lam[worst].max())
            with np.errstate(over="ignore"):  # the message's figure, past the kernel's clamp
                growth = float(np.exp(lam_max * dt))
            raise ValueError(
                f"dt={dt!r} s is too long for these parameters: the unstable mode "
                f"(λ = {lam_max:.4g} 1/s) grows by {growth:.3g} over one period, "
                f"beyond the {_MAX_GROWTH_PER_PERIOD:g} at which float64 loses its meaning; "
                f"use dt <= {math.floor(1e4 * math.log(_MAX_GROWTH_PER_PERIOD) / lam_max) / 1e4:g} s"
            )
        hold = V * (dt * portable.exprel(lam * dt))[..., None, :]  # V diag(h exprel(λ h))
        A_d = portable.matmul(V * exp_lam[..., None, :], V_inv)
        C_phi = portable.matmul(hold, beta)
        # W[j, i, k] = V[k, i] β[i, j], flattened over (j, i) to contract with gap_j ψ_ji.
        W_flat = np.swapaxes(beta, -1, -2)[..., :, :, None] * np.swapaxes(V, -1, -2)[..., None, :, :]
        W_flat = W_flat.reshape(W_flat.shape[:-3] + (8, 4))
        push = np.zeros(mass.shape + (4, 1))  # a unit force on the mass: ẋ2 += 1/M
        push[..., 1, 0] = 1.0 / mass
        force_response = portable.matmul(hold, portable.matmul(V_inv, push))[..., 0]
        return cls(eigenvalues=lam, eigenvectors=V, eigenvectors_inv=V_inv, modal_input=beta,
                   activation_rates=activation_rates(params), exp_lam=exp_lam,
                   affine_map=np.concatenate((A_d, C_phi, np.swapaxes(W_flat, -1, -2)), axis=-1),
                   force_response=force_response, mass=mass)


def _eig_block_symmetric(S: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Eigenvalues, unit eigenvectors and their inverse for scaled mechanical matrices ``S``
    (..., 4, 4), in :mod:`mt_gym.portable` arithmetic (the same bits on every CPU).

    ``x̃1`` drives nothing (the first column of ``S`` is zero), so ``λ = 0`` with eigenvector
    ``e1``; the ``(x2, F1, F2)`` block is symmetric (the scaling), so its eigenpairs
    ``(λ, q)`` come from :func:`~mt_gym.portable.eigh3`, and each eigenvector of ``S`` is
    ``(r, q)``, ``r = s·q / λ`` with ``s`` the first row's block entries. With ``Q``
    orthogonal, ``[[1, r^T], [0, Q]]`` has the inverse ``[[1, -(Q r)^T], [0, Q^T]]``; the
    columns are then scaled to unit length. Any order of the modes is as good (every formula
    of the step sums over them); a zero ``λ`` of the block (a defective ``S``) gives an
    infinite entry, which the condition check refuses.
    """
    lam, Q = portable.eigh3(S[..., 1:, 1:])
    batch = S.shape[:-2]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = portable.matmul(S[..., 0:1, 1:], Q)[..., 0, :] / lam
        Qr = portable.matmul(Q, r[..., :, None])[..., 0]
        norm = np.sqrt(r * r + ((Q[..., 0, :] * Q[..., 0, :] + Q[..., 1, :] * Q[..., 1, :])
                                + Q[..., 2, :] * Q[..., 2, :]))
        W = np.zeros(batch + (4, 4))
        W[..., 0, 0] = 1.0
        W[..., 0, 1:] = r / norm
        W[..., 1:, 1:] = Q / norm[..., None, :]
        W_inv = np.zeros(batch + (4, 4))
        W_inv[..., 0, 0] = 1.0
        W_inv[..., 0, 1:] = -Qr
        W_inv[..., 1:, 1:] = np.swapaxes(Q, -1, -2) * norm[..., :, None]
    return np.concatenate((np.zeros(batch + (1,)), lam), axis=-1), W, W_inv


class ExactStep:
    """Exact zero-order-hold transition ``x(t + h) = Φ_h(x(t), u)`` for fixed params and ``h``.

    Parameters
    ----------
    params : PlantParams
    dt : float
        Hold period ``h`` [s], positive and finite.

    Attributes
    ----------
    eigenvalues : ndarray, shape (4,)
        ``λ`` of the mechanical matrix ``A`` of eq. (14) [1/s].
    eigenvectors, eigenvectors_inv : ndarray, shape (4, 4)
        ``V`` and ``V^{-1}``.
    modal_input : ndarray, shape (4, 2)
        ``β = V^{-1} B``, activations to modal force rates.
    activation_rates : tuple of ndarray, shape (2,)
        ``(c1, c2, c3)`` per muscle [1/s].

    Raises
    ------
    ValueError
        If ``dt`` is not positive and finite, if the parameters make ``A`` (nearly) defective
        (the net mechanical damping zero, or parameters many orders of magnitude away from
        physiological ones), or if the unstable mode grows by more than ``1e8`` over one
        period (float64 keeps no meaning past that: with the paper's values ``dt`` must not
        exceed 0.9575 s).

    Notes
    -----
    The excitations must lie in [0, 1] (Zajac's model; the envs clip them). The map is exact
    to round-off there.
    """

    def __init__(self, params: PlantParams, dt: float) -> None:
        dt = require_positive("dt", dt)
        self.params = params
        self.dt = dt
        c = StepConstants.of(params, dt)
        self.eigenvalues = lam = c.eigenvalues
        self.eigenvectors = c.eigenvectors
        self.eigenvectors_inv = c.eigenvectors_inv
        self.modal_input = c.modal_input
        self.activation_rates = c1, c2, c3 = c.activation_rates
        self._exp_lam = exp_lam = c.exp_lam
        self._A_d_T = np.ascontiguousarray(c.affine_map[:, :4].T)
        self._C_phi_T = np.ascontiguousarray(c.affine_map[:, 4:6].T)
        self._W_flat = np.ascontiguousarray(c.affine_map[:, 6:].T)
        # Pairs (j, i) whose rates can meet for some u in [0, 1]: -λ_i within the range of μ_j.
        margin = _DIVIDED_DIFFERENCE_MARGIN / dt
        self._close_pairs = [
            (j, i)
            for j in range(2)
            for i in range(4)
            if c1[j] - margin <= -lam[i] <= c1[j] + c2[j] + margin
        ]
        self._lam_column, self._exp_lam_column = lam[:, None], exp_lam[:, None]
        self._rate_columns = tuple(c[:, None] for c in (c1, c2, c3))
        #: Response of (x̃1, x2, F1, F2) after one period to a unit force [N] on the mass, held
        #: over the period, pushing in the direction of increasing x1 (eq. 8 with an external
        #: force): by linearity it adds ``force_response * force`` to any step.
        self.force_response = c.force_response
        # y(h) = [A_d | C_φ | W] (y, a∞, gap ψ): the whole map as one 4 x 14 matrix.
        self._affine_map = c.affine_map
        self._scalars = tuple(tuple(v.tolist()) for v in (lam, exp_lam, c1, c2, c3))

    def __call__(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Advance ``x`` by one hold period with excitation ``u`` held constant.

        Parameters
        ----------
        x : array_like, shape (..., 6)
            State in SI units.
        u : array_like, shape (..., 2)
            Excitations in [0, 1]; not clipped here.

        Returns
        -------
        ndarray, shape (..., 6)
        """
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        columns = np.broadcast_to(x, batch + (6,)).reshape(-1, 6).T
        excitations = np.broadcast_to(u, batch + (2,)).reshape(-1, 2).T
        return self.advance_columns(columns, excitations).T.reshape(batch + (6,))

    def advance_columns(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`__call__` on states stored as columns: ``x`` shape (6, n), ``u`` shape (2, n),
        returning a new (6, n) array. Each row is contiguous, so every operation is a
        vectorised loop over the n sub-envs, and the mechanical part is one (4, 14) x (14, n)
        matrix product (the vector env's layout)."""
        c1, c2, c3 = self._rate_columns
        return advance_columns(self.dt, self._lam_column, self._exp_lam_column, c1, c2, c3,
                               self._affine_map, x, u)


def advance_columns(h: float, lam: NDArray[np.float64], exp_lam: NDArray[np.float64],
                    c1: NDArray[np.float64], c2: NDArray[np.float64], c3: NDArray[np.float64],
                    affine_map: NDArray[np.float64], x: NDArray[np.float64],
                    u: NDArray[np.float64]) -> NDArray[np.float64]:
    """The exact step on columns, operation for operation as the compiled kernel's
    ``plant_column`` (``_kernel_core.h``), so the two give the same bits.

    ``x`` (6, n), ``u`` (2, n); ``lam``, ``exp_lam`` (4, 1) for one plant or (4, n) for one a
    column, ``c1, c2, c3`` (2, 1) or (2, n), ``affine_map`` (4, 14) or (n, 4, 14). The ten
    quotients ``1/(λ_k + μ_j)`` and ``1/μ_j`` come from two divisions; a column where some
    ``|λ_k + μ_j| h < 0.1`` is computed again with true divisions and, where the rates are that
    close, ``ψ = h e^{max(λ, -μ) h} exprel(-|λ + μ| h)`` with ``exprel`` by its series to
    ``z^10`` (the divided difference would cancel). Returns a new (6, n) array.
    """
    mu = u * c2 + c1                                      # (2, n)
    d = lam[None] + mu[:, None]                           # (2, 4, n)
    e = portable.exp(mu * -h)
    elam = exp_lam[None]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p01, p23 = d[:, 0] * d[:, 1], d[:, 2] * d[:, 3]
        q = 1.0 / (p01 * p23 * mu)
        inv_mu = p01 * p23 * q
        q = q * mu
        inv_d = np.stack((d[:, 1] * p23 * q, d[:, 0] * p23 * q, p01 * d[:, 3] * q,
                          p01 * d[:, 2] * q), axis=1)
        ai = (u * c3) * inv_mu
        g = x[4:] - ai
        forced = (elam - e[:, None]) * g[:, None] * inv_d  # (2, 4, n)
        z = np.where(d < 0.0, d, -d) * h
        close = z > -SERIES_BELOW
        redo = np.flatnonzero(close.any(axis=(0, 1)))
        if redo.size:  # rare: the columns with close rates, as the kernel's second pass
            ai[:, redo] = (u[:, redo] * c3[:, redo if c3.shape[1] > 1 else [0]]) / mu[:, redo]
            g[:, redo] = x[4:, redo] - ai[:, redo]
            gr = g[:, None, redo]
            dr, zr = d[..., redo], z[..., redo]
            er = e[:, None, redo]
            elr = elam[..., redo if elam.shape[-1] > 1 else [0]]
            p = np.full_like(zr, EXPREL_SERIES[0])
            for c in EXPREL_SERIES[1:]:
                p = p * zr + c
            lam_r = lam[None, :, redo if lam.shape[-1] > 1 else [0]]
            series = gr * (h * np.where(lam_r > -mu[:, None, redo], elr, er) * p)
            forced[..., redo] = np.where(close[..., redo], series, (elr - er) * gr / dr)
    n = x.shape[1]
    zs = [x[0], x[1], x[2], x[3], ai[0], ai[1], *forced.reshape(8, n)]
    out = np.empty((6, n))
    # the product summed over z's rows in order, as the kernel's DOT14 (a BLAS product would
    # round by the CPU's kernel)
    M = affine_map[..., None] if affine_map.ndim == 2 else np.moveaxis(affine_map, 0, -1)
    y = M[:, 0] * zs[0]
    for k in range(1, 14):
        y = y + M[:, k] * zs[k]
    out[:4] = y
    out[4:] = ai + g * e
    return out


@lru_cache(maxsize=128)
def exact_step(params: PlantParams, dt: float) -> ExactStep:
    """The cached :class:`ExactStep` for ``(params, dt)``.

    Examples
    --------
    Activations follow their closed form:

    >>> p = PlantParams()
    >>> x = exact_step(p, 0.01)([0.0, 0, 0, 0, 0, 0], [1.0, 0.0])
    >>> bool(np.isclose(x[4], 1 - np.exp(-p.muscle1.c3 * 0.01)))
    True
    """
    return ExactStep(params, dt)
