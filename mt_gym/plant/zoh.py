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
analysis and the optimal-control transcription all use its constants. It evaluates the map two
ways, both from the same precomputed matrices: batched over arrays (one BLAS product a step,
for the vector env and analysis) and on six Python floats (for the single env, where numpy's
per-call overhead would dominate). ``tests/test_zoh.py`` checks both against scipy's Radau and
against each other. An explicit fixed-step Runge-Kutta would be unstable at 10 ms (tendon poles
near ``-1342 1/s``).
"""

from __future__ import annotations

import math
import threading
from contextlib import nullcontext
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import exprel

from ..checks import require_positive
from .dynamics import activation_rates, mechanical_matrices
from .params import PlantParams

__all__ = ["ExactStep", "StepConstants", "exact_step", "step"]

_MAX_EIGENVECTOR_CONDITION = 1e8
#: Largest growth ``e^{λ_max h}`` of the unstable mode over one period: past it an error of one
#: ulp in the state becomes more than 1e-8 of it within a step, so the step is still exact in
#: form but no longer meaningful in float64 (with the paper's values, ``h`` up to 0.9575 s).
_MAX_GROWTH_PER_PERIOD = 1e8
#: Smallest ``|λ + μ| h`` for which the plain divided difference ``ψ`` loses no more than
#: ``eps / 1e-3 ≈ 2e-13`` relative accuracy.
_DIVIDED_DIFFERENCE_MARGIN = 1e-3
#: Largest batch whose scratch arrays :meth:`ExactStep.advance_columns` keeps (224 B a column).
_MAX_WORKSPACE_COLUMNS = 1 << 16


class StepConstants:
    """The constants of :class:`ExactStep` for one plant, or for n plants at once.

    ``StepConstants.of(params, dt)`` computes them from a :class:`PlantParams`, or from
    :func:`~mt_gym.plant.params.plant_columns` (array-valued fields of shape (n,)): then every
    attribute has a leading axis n, and each plant's constants are those of ``ExactStep`` for
    it to round-off, by the same operations (stacked LAPACK and BLAS calls, one per plant)
    except the eigen-decomposition, which for n plants uses the structure of the scaled
    matrix (:func:`_eig_block_symmetric`: a symmetric 3 x 3 ``eigh``, several times faster;
    the modes may come in another order). This is the only derivation of the exact step's
    constants, for :class:`ExactStep` and for the domain randomisation's many plants
    (:meth:`StackedExactStep.set_constants
    <mt_gym.plant.stacked.StackedExactStep.set_constants>`), whose plants (one or many) all
    take the same route, so that the single and the vector env agree bit for bit.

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
        if mass.ndim:  # many plants (the domain randomisation's resets): the faster route
            eigvals, W = _eig_block_symmetric(scaled)
        else:
            eigvals, W = np.linalg.eig(scaled)
            if np.any(np.abs(eigvals.imag).max(-1) > 1e-9 * np.abs(eigvals).max(-1)):
                raise ValueError("mechanical matrix has complex eigenvalues; parameters "
                                 "unphysical")
            W = W.real
        try:
            W_inv = np.linalg.inv(W)
        except np.linalg.LinAlgError:  # singular: the exact condition number below refuses it
            W_inv = None
        # cond_2(W) <= |W|_F |W^-1|_F, which costs next to nothing once W^-1 is known: it
        # settles every physical plant, and only where it does not is the exact condition
        # number (an SVD per plant) computed, so the test is still cond_2(W) <= 1e8.
        if W_inv is None or not np.all(
                np.linalg.norm(W, axis=(-2, -1)) * np.linalg.norm(W_inv, axis=(-2, -1))
                <= _MAX_EIGENVECTOR_CONDITION) and \
                not np.all(np.linalg.cond(W) <= _MAX_EIGENVECTOR_CONDITION):
            raise ValueError(
                "the mechanical matrix of eq. (14) is (nearly) defective for these parameters "
                "(mass, viscosity, F0M, LsT, L0M/τc): its eigenvectors are ill-conditioned, so "
                "no exact step can be computed in float64; use physiological values")
        lam = eigvals.real
        V = scale[..., :, None] * W
        V_inv = (np.linalg.inv(W) if W_inv is None else W_inv) / scale[..., None, :]
        beta = V_inv @ B
        with np.errstate(over="ignore"):  # an overflow is refused just below
            exp_lam = np.exp(lam * dt)
        if not np.all(exp_lam.max(-1) <= _MAX_GROWTH_PER_PERIOD):
            worst = np.unravel_index(np.argmax(np.where(np.isnan(exp_lam), np.inf, exp_lam)),
                                     exp_lam.shape)[:-1]
            lam_max = float(lam[worst].max())
            growth = float(exp_lam[worst].max())
            raise ValueError(
                f"dt={dt!r} s is too long for these parameters: the unstable mode "
                f"(λ = {lam_max:.4g} 1/s) grows by {growth:.3g} over one period, "
                f"beyond the {_MAX_GROWTH_PER_PERIOD:g} at which float64 loses its meaning; "
                f"use dt <= {math.floor(1e4 * math.log(_MAX_GROWTH_PER_PERIOD) / lam_max) / 1e4:g} s"
            )
        hold = V * (dt * exprel(lam * dt))[..., None, :]  # V diag(h exprel(λ h))
        A_d = (V * exp_lam[..., None, :]) @ V_inv
        C_phi = hold @ beta
        # W[j, i, k] = V[k, i] β[i, j], flattened over (j, i) to contract with gap_j ψ_ji.
        W_flat = np.swapaxes(beta, -1, -2)[..., :, :, None] * np.swapaxes(V, -1, -2)[..., None, :, :]
        W_flat = W_flat.reshape(W_flat.shape[:-3] + (8, 4))
        push = np.zeros(mass.shape + (4, 1))  # a unit force on the mass: ẋ2 += 1/M
        push[..., 1, 0] = 1.0 / mass
        force_response = (hold @ (V_inv @ push))[..., 0]
        return cls(eigenvalues=lam, eigenvectors=V, eigenvectors_inv=V_inv, modal_input=beta,
                   activation_rates=activation_rates(params), exp_lam=exp_lam,
                   affine_map=np.concatenate((A_d, C_phi, np.swapaxes(W_flat, -1, -2)), axis=-1),
                   force_response=force_response, mass=mass)


def _eig_block_symmetric(S: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Eigenvalues and unit eigenvectors of scaled mechanical matrices ``S`` (..., 4, 4).

    ``x̃1`` drives nothing (the first column of ``S`` is zero), so ``λ = 0`` with eigenvector
    ``e1``; the ``(x2, F1, F2)`` block is symmetric (the scaling), so its eigenpairs
    ``(λ, q)`` come from ``eigh``, several times faster than ``eig`` on 4 x 4, and each
    eigenvector of ``S`` is ``(s q / λ, q)`` with ``s`` the first row's block entries. Any order
    of the modes is as good (every formula of the step sums over them); a zero ``λ`` of the
    block (a defective ``S``) gives an infinite entry, which the condition check refuses.
    """
    lam, Q = np.linalg.eigh(S[..., 1:, 1:])
    batch = S.shape[:-2]
    W = np.zeros(batch + (4, 4))
    W[..., 0, 0] = 1.0
    W[..., 1:, 1:] = Q
    with np.errstate(divide="ignore", invalid="ignore"):
        W[..., 0, 1:] = (S[..., 0:1, 1:] @ Q)[..., 0, :] / lam
    W /= np.sqrt((W * W).sum(axis=-2))[..., None, :]
    return np.concatenate((np.zeros(batch + (1,)), lam), axis=-1), W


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
    The excitations must lie in [0, 1] (Zajac's model; the envs clip them). Both evaluations
    of the map are exact to round-off there.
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
        self._workspaces = threading.local()

    def _psi_stable(self, lam_i: float, mu_j: ArrayLike) -> NDArray[np.float64]:
        h = self.dt
        return h * np.exp(np.maximum(lam_i, -mu_j) * h) * exprel(-np.abs(lam_i + mu_j) * h)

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
        matrix product (the vector env's layout). The same formulas as :meth:`advance`."""
        n = x.shape[1]
        c1, c2, c3 = self._rate_columns
        z, rates, denominator = self._workspace(n)
        mu, exp_mu, a_gap = rates
        # z = (y, a∞, gap ψ) column by column, the right-hand side of the affine map.
        z[:4] = x[:4]
        a_inf = z[4:6]
        # Whole-array broadcasts, not loops over rows: at small n (training with a few envs)
        # the number of numpy calls is the cost.
        np.multiply(u, c2, out=mu)
        mu += c1
        np.multiply(u, c3, out=a_inf)
        a_inf /= mu
        np.multiply(mu, -self.dt, out=exp_mu)
        np.exp(exp_mu, out=exp_mu)
        np.subtract(x[4:], a_inf, out=a_gap)
        out = np.empty((6, n))
        np.multiply(a_gap, exp_mu, out=out[4:])
        out[4:] += a_inf
        # gap_j ψ_ji = gap_j (e^{λ_i h} - e^{-μ_j h}) / (λ_i + μ_j), both muscles in (2, 4, n).
        forced = z[6:].reshape(2, 4, n)
        np.subtract(self._exp_lam_column, exp_mu[:, None, :], out=forced)
        forced *= a_gap[:, None, :]
        np.add(self._lam_column, mu[:, None, :], out=denominator)
        with np.errstate(invalid="ignore", divide="ignore") if self._close_pairs else nullcontext():
            forced /= denominator  # 0/0 where the rates meet, replaced just below
        for j, i in self._close_pairs:
            forced[j, i] = a_gap[j] * self._psi_stable(self.eigenvalues[i], mu[j])
        np.matmul(self._affine_map, z, out=out[:4])
        return out

    def _workspace(self, n: int) -> tuple[NDArray[np.float64], ...]:
        """Scratch arrays of :meth:`advance_columns` for ``n`` columns, kept between calls.

        Fresh temporaries of this size (up to 448 KiB at n = 4096) go through malloc's
        large-block path, which can hand pages back to the system and fault them in again on
        every call, and start cold in the cache; reused ones stay hot. They are per thread
        (numpy releases the GIL inside its loops, so threads must not share them), and only the
        last ``n`` up to ``_MAX_WORKSPACE_COLUMNS`` is kept, so a huge batch holds no memory.
        """
        work = getattr(self._workspaces, "arrays", None)
        if work is None or work[0].shape[1] != n:
            work = (np.empty((14, n)), np.empty((3, 2, n)), np.empty((2, 4, n)))
            if n <= _MAX_WORKSPACE_COLUMNS:
                self._workspaces.arrays = work
        return work

    def __getstate__(self) -> dict[str, object]:
        state = self.__dict__.copy()
        del state["_workspaces"]  # thread-local scratch: neither picklable nor worth copying
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._workspaces = threading.local()

    def advance(
        self, x: tuple[float, ...] | list[float], u1: float, u2: float
    ) -> tuple[float, float, float, float, float, float]:
        """:meth:`__call__` for one state given as six Python floats and excitations ``u1, u2``
        in [0, 1]; returns six floats. The same matrices, with the ``u``-dependent scalars
        computed on floats to avoid numpy's per-call overhead (the single env's hot path)."""
        lam, exp_lam, c1, c2, c3 = self._scalars
        h = self.dt
        y0, y1, y2, y3, a1, a2 = x
        mu1 = c1[0] + c2[0] * u1
        mu2 = c1[1] + c2[1] * u2
        e1 = math.exp(-h * mu1)
        e2 = math.exp(-h * mu2)
        ai1 = c3[0] * u1 / mu1
        ai2 = c3[1] * u2 / mu2
        g1 = a1 - ai1
        g2 = a2 - ai2
        z = [y0, y1, y2, y3, ai1, ai2]
        if self._close_pairs:
            z += [g1 * float(self._psi_stable(lam[i], mu1)) for i in range(4)]
            z += [g2 * float(self._psi_stable(lam[i], mu2)) for i in range(4)]
        else:
            z += [g1 * (exp_lam[i] - e1) / (lam[i] + mu1) for i in range(4)]
            z += [g2 * (exp_lam[i] - e2) / (lam[i] + mu2) for i in range(4)]
        y = (self._affine_map @ np.array(z)).tolist()
        return (y[0], y[1], y[2], y[3], ai1 + g1 * e1, ai2 + g2 * e2)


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
        Excitations in [0, 1], held constant over the step.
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
