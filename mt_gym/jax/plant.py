r"""The exact zero-order-hold step of eq. (14) in ``jax.numpy``, float64.

The same map as :mod:`mt_gym.plant.zoh`: with ``u`` held over a period ``h`` each activation
relaxes exponentially, ``a(h) = a_∞ + (a_0 - a_∞) e^{-μ h}`` with ``μ = c1 + c2 u`` and
``a_∞ = c3 u / μ`` (eq. (1)), and the mechanical part ``y = (x̃1, x2, F1, F2)`` is

.. math::

    y(h) = [A_d \mid C_\varphi \mid W]\,\big(y(0),\ a_\infty,\
           (a_{0j} - a_{\infty j})\,\psi_{ji}\big),
    \qquad \psi_{ji} = h\, e^{\max(\lambda_i, -\mu_j) h}\,
                       \mathrm{exprel}(-|\lambda_i + \mu_j| h),

where ``|λ_i + μ_j| h`` is small (below :data:`mt_gym.plant.zoh.SERIES_BELOW`), the divided
difference ``(e^{λ_i h} - e^{-μ_j h}) / (λ_i + μ_j)`` elsewhere, as
:meth:`mt_gym.plant.ExactStep.advance_columns` and the compiled kernel evaluate it: a step computes
two exponentials, ``e^{-μ_j h}``. No ODE solver and no Euler step: the only
approximations are float64 round-off.

The constants ``[A_d | C_φ | W]``, ``λ``, ``e^{λh}`` and the activation rates depend on the
plant and ``h`` only. :func:`step_constants` computes them inside JAX (so that ``jit``,
``vmap`` over plants and ``grad`` with respect to plant parameters go through them) by the
route of :func:`mt_gym.plant.zoh._eig_block_symmetric`: scaling each tendon force by
``sqrt(k M)`` makes the ``(x2, F1, F2)`` block of the mechanical matrix symmetric, so a
symmetric ``eigh`` of a 3 x 3 matrix gives all four modes (``x̃1`` adds ``λ = 0``), with
well-conditioned eigenvectors and a closed-form inverse. :func:`constants_from_numpy` takes
them from :class:`~mt_gym.plant.zoh.StepConstants` instead, bit for bit those of the numpy
step.

The numpy step refuses plants whose eigenvectors are ill-conditioned or whose unstable mode
grows by more than 1e8 in one period; JAX cannot raise inside ``jit``, so those checks are made
once, in numpy, where the env's parameters are built (:func:`mt_gym.jax.make`), and for a
randomisation at every corner of its ranges, as the numpy envs do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar

import jax
import jax.numpy as jnp
import numpy as np
from typing_extensions import dataclass_transform  # typing's from 3.11; gymnasium requires it

from ..plant import PlantParams
from ..plant.params import TENDON_STIFFNESS_FACTOR
from ..plant.zoh import EXPREL_SERIES, SERIES_BELOW, StepConstants

__all__ = ["PlantArrays", "StepArrays", "constants_from_numpy", "exact_step", "exprel",
           "plant_arrays", "step_constants"]

Array = Any
_T = TypeVar("_T")

#: Below this ``|z|`` :func:`exprel` uses its Taylor series: ``expm1(z)/z`` loses relative
#: accuracy ``~eps/|z|`` only through the division, which at 1e-5 is still below 1e-11, and the
#: three-term series is exact to ``z³/24 ≈ 4e-17`` there.
_EXPREL_SERIES = 1e-5


@dataclass_transform(frozen_default=True)
def _dataclass(cls: type[_T]) -> type[_T]:
    """A frozen dataclass registered as a pytree whose fields are all leaves."""
    frozen: Any = dataclass(frozen=True)(cls)  # a dataclass now, which type[_T] does not say
    names = [f.name for f in dataclasses.fields(frozen)]
    return jax.tree_util.register_dataclass(frozen, data_fields=names, meta_fields=[])


@_dataclass
class PlantArrays:
    """The physical parameters of :class:`~mt_gym.plant.PlantParams` as arrays (a pytree).

    Per-muscle fields have shape (..., 2), muscle 1 first; plant fields shape (...). Leading
    axes are batch axes (``vmap`` over plants).

    Attributes
    ----------
    mass, viscosity : array
        ``M`` [kg], ``Fv`` [N s/m].
    length, target : array
        ``L`` [m], ``xd`` [m].
    optimal_fiber_length, tendon_slack_length : array, shape (..., 2)
        ``L0M``, ``LsT`` [m].
    max_isometric_force : array, shape (..., 2)
        ``F0M`` [N].
    time_scale, activation_time, deactivation_time : array, shape (..., 2)
        ``τc``, ``τact``, ``τdact`` [s].
    """

    mass: Array
    viscosity: Array
    length: Array
    target: Array
    optimal_fiber_length: Array
    tendon_slack_length: Array
    max_isometric_force: Array
    time_scale: Array
    activation_time: Array
    deactivation_time: Array

    @property
    def stiffness(self) -> Array:
        """``k = 30 F0M / LsT`` [N/m] per muscle, eq. (6)."""
        return TENDON_STIFFNESS_FACTOR * self.max_isometric_force / self.tendon_slack_length

    @property
    def force_decay_rate(self) -> Array:
        """``b = 30 Vm / LsT`` [1/s] per muscle, eq. (6)."""
        return TENDON_STIFFNESS_FACTOR * (self.optimal_fiber_length / self.time_scale) \
            / self.tendon_slack_length

    @property
    def force_rate_per_activation(self) -> Array:
        """``g = k Vm`` [N/s] per muscle, eq. (6)."""
        return self.stiffness * (self.optimal_fiber_length / self.time_scale)

    @property
    def activation_rates(self) -> tuple[Array, Array, Array]:
        """``(c1, c2, c3)`` [1/s] per muscle, eq. (14)."""
        beta = self.activation_time / self.deactivation_time
        return (beta / self.activation_time, (1.0 - beta) / self.activation_time,
                1.0 / self.activation_time)

    def error_range(self) -> tuple[Array, Array]:
        """Feasible ``(low, high)`` of ``x̃1`` [m]: both fibres within [0.5, 1.5] ``L0M``
        (:attr:`mt_gym.plant.PlantParams.error_range`)."""
        l0, ls = self.optimal_fiber_length, self.tendon_slack_length
        x1_low = jnp.maximum(ls[..., 0] + 0.5 * l0[..., 0], self.length - ls[..., 1] - 1.5 * l0[..., 1])
        x1_high = jnp.minimum(ls[..., 0] + 1.5 * l0[..., 0], self.length - ls[..., 1] - 0.5 * l0[..., 1])
        return self.target - x1_high, self.target - x1_low


def plant_arrays(params: PlantParams) -> PlantArrays:
    """:class:`PlantArrays` of one validated :class:`~mt_gym.plant.PlantParams` (float64)."""
    m1, m2 = params.muscle1, params.muscle2

    def pair(name: str) -> Array:
        return jnp.array([getattr(m1, name), getattr(m2, name)], dtype=jnp.float64)

    return PlantArrays(
        *(jnp.asarray(v, dtype=jnp.float64) for v in (params.mass, params.viscosity,
                                                      params.length, params.target)),
        *(pair(name) for name in ("optimal_fiber_length", "tendon_slack_length",
                                  "max_isometric_force", "time_scale", "activation_time",
                                  "deactivation_time")))


@_dataclass
class StepArrays:
    """The constants of the exact step for one plant and period (a pytree; leading axes are
    batch axes).

    Attributes
    ----------
    eigenvalues : array, shape (..., 4)
        ``λ`` [1/s] of the mechanical matrix of eq. (14).
    exp_lam : array, shape (..., 4)
        ``e^{λ h}``.
    rates : array, shape (..., 3, 2)
        ``(c1, c2, c3)`` x muscle [1/s].
    affine_map : array, shape (..., 4, 14)
        ``[A_d | C_φ | W]`` (the order of :class:`~mt_gym.plant.zoh.StepConstants`).
    force_response : array, shape (..., 4)
        Response of ``(x̃1, x2, F1, F2)`` after one period to a unit force [N] on the mass held
        over it (:attr:`mt_gym.plant.ExactStep.force_response`).
    dt : array
        ``h`` [s].
    """

    eigenvalues: Array
    exp_lam: Array
    rates: Array
    affine_map: Array
    force_response: Array
    dt: Array


def exprel(z: Array) -> Array:
    """``(e^z - 1)/z``, 1 at ``z = 0``, with finite gradients everywhere (the series branch
    never divides by zero)."""
    small = jnp.abs(z) < _EXPREL_SERIES
    safe = jnp.where(small, 1.0, z)
    return jnp.where(small, 1.0 + z * (0.5 + z / 6.0), jnp.expm1(safe) / safe)


def step_constants(plant: PlantArrays, dt: Array) -> StepArrays:
    """The exact step's constants of ``plant`` at period ``dt`` [s], computed in JAX.

    One plant (batch over plants with ``vmap``). The mechanical matrix ``A`` of eq. (14) is
    scaled to ``S = D^{-1} A D``, ``D = diag(1, 1, sqrt(k1 M), sqrt(k2 M))``, whose
    ``(x2, F1, F2)`` block is symmetric; with its eigenpairs ``(λ, q)`` the eigenvectors of
    ``S`` are ``e1`` (``λ = 0``) and ``(s·q/λ, q)``, ``s`` the block entries of the first row,
    so ``U = [[1, r], [0, Q]]`` and ``U^{-1} = [[1, -r Q^T], [0, Q^T]]`` exactly.

    Parameters
    ----------
    plant : PlantArrays
        Unbatched (plant fields scalars, muscle fields shape (2,)).
    dt : float or array
        Hold period ``h`` [s].

    Returns
    -------
    StepArrays
    """
    dt = jnp.asarray(dt, dtype=jnp.float64)
    M, Fv = plant.mass, plant.viscosity
    k, b, g = plant.stiffness, plant.force_decay_rate, plant.force_rate_per_activation
    root = jnp.sqrt(k * M)  # D's force entries
    # S[1:, 1:] of S = D^{-1} A D: A[1, 2] = 1/M, A[2, 1] = k1 -> both sqrt(k1/M) after scaling
    s1, s2 = root[0] / M, root[1] / M
    block = jnp.array([[-Fv / M, s1, -s2],
                       [s1, -b[0], 0.0],
                       [-s2, 0.0, -b[1]]])
    lam3, Q = jnp.linalg.eigh(block)
    # first row of S: only S[0, 1] = -1, so s·q = -Q[0, :]
    r = -Q[0, :] / lam3
    lam = jnp.concatenate((jnp.zeros(1), lam3))
    U = jnp.zeros((4, 4)).at[0, 0].set(1.0).at[0, 1:].set(r).at[1:, 1:].set(Q)
    U_inv = jnp.zeros((4, 4)).at[0, 0].set(1.0).at[0, 1:].set(-(r @ Q.T)).at[1:, 1:].set(Q.T)
    scale = jnp.concatenate((jnp.ones(2), root))
    V = scale[:, None] * U
    V_inv = U_inv / scale[None, :]
    B = jnp.zeros((4, 2)).at[2, 0].set(g[0]).at[3, 1].set(g[1])
    beta = V_inv @ B
    exp_lam = jnp.exp(lam * dt)
    hold = V * (dt * exprel(lam * dt))[None, :]
    A_d = (V * exp_lam[None, :]) @ V_inv
    C_phi = hold @ beta
    # W[k, (j, i)] = V[k, i] β[i, j], columns in the (j, i) order of the z vector
    W = (V[:, None, :] * beta.T[None, :, :]).reshape(4, 8)
    push = jnp.zeros(4).at[1].set(1.0 / M)
    force_response = hold @ (V_inv @ push)
    c1, c2, c3 = plant.activation_rates
    return StepArrays(lam, exp_lam, jnp.stack((c1, c2, c3)),
                      jnp.concatenate((A_d, C_phi, W), axis=1), force_response, dt)


def constants_from_numpy(params: PlantParams, dt: float) -> StepArrays:
    """The constants of :class:`~mt_gym.plant.zoh.StepConstants` for one plant, as arrays: the
    numpy step's own matrices (its checks included: ``ValueError`` for a plant it refuses)."""
    c = StepConstants.of(params, float(dt))
    return StepArrays(*(jnp.asarray(np.asarray(v), dtype=jnp.float64) for v in (
        c.eigenvalues, c.exp_lam, np.stack(c.activation_rates), c.affine_map,
        c.force_response, float(dt))))


def exact_step(constants: StepArrays, x: Array, u: Array) -> Array:
    """Advance the state ``x`` (6,) [SI] by one period under excitations ``u`` (2,) in [0, 1]
    held over it: the exact solution of eq. (14) (module docstring). Not clipped here.

    ``ψ`` is evaluated as :meth:`mt_gym.plant.ExactStep.advance_columns` does: the divided
    difference ``(e^{λh} - e^{-μh}) / (λ + μ)`` from the two exponentials the step needs anyway, and, where
    ``|λ + μ| h`` is below the same threshold (the difference would cancel), the series of
    ``exprel``. So a step takes two exponentials, not ten; both branches are finite, so the
    gradient is too."""
    h = constants.dt
    c1, c2, c3 = constants.rates
    mu = c1 + c2 * u
    a_inf = c3 * u / mu
    a_gap = x[4:] - a_inf
    e_mu = jnp.exp(-h * mu)[:, None]
    lam, e_lam = constants.eigenvalues[None, :], constants.exp_lam[None, :]
    d = lam + mu[:, None]
    z = -jnp.abs(d) * h
    close = z > -SERIES_BELOW
    series = EXPREL_SERIES[0]
    for c in EXPREL_SERIES[1:]:
        series = series * z + c
    psi = jnp.where(close, h * jnp.where(lam > -mu[:, None], e_lam, e_mu) * series,
                    (e_lam - e_mu) / jnp.where(close, 1.0, d))
    y = constants.affine_map @ jnp.concatenate((x[:4], a_inf, (a_gap[:, None] * psi).reshape(8)))
    return jnp.concatenate((y, a_inf + a_gap * e_mu[:, 0]))
