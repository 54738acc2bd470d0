r"""The exact step of many plants at once: one :class:`ExactStep` per column, stacked.

Domain randomisation gives every sub-env of a vector env its own parameters, so the constant
matrices of the exact step (:mod:`mt_gym.plant.zoh`) differ per sub-env. :class:`StackedExactStep`
keeps each sub-env's :class:`ExactStep` constants side by side and evaluates the same affine map

.. math::

    y(h) = [A_d \mid C_\varphi \mid W]\,(y(0),\ a_\infty,\ (a_{0j} - a_{\infty j})\,\psi_{ji}),

column by column. The constants are those of :class:`ExactStep` (nothing is re-derived here);
only the ``u``-dependent scalars are recomputed, with every divided difference ``ψ`` in its
cancellation-free form

.. math:: \psi_{ji} = h\, e^{\max(\lambda_i, -\mu_j) h}\, \mathrm{exprel}(-|\lambda_i + \mu_j| h),

which equals ``(e^{λ_i h} - e^{-μ_j h}) / (λ_i + μ_j)`` identically and stays exact when a
sampled plant puts a mode rate next to an activation rate.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .zoh import ExactStep, StepConstants, advance_columns

__all__ = ["StackedExactStep"]

#: Entries of a row of :meth:`StackedExactStep.kernel_constants` (``S_*`` in
#: ``_kernel_core.h``): λ, e^{λh}, the activation rates (c1, c2, c3) x muscle, the affine map.
_LAM, _EXP_LAM, _RATES, _MAP = slice(0, 4), slice(4, 8), slice(8, 14), slice(14, 70)
_ROW = 70


class StackedExactStep:
    """:meth:`ExactStep.advance_columns` with different parameters in every column.

    Parameters
    ----------
    steps : sequence of ExactStep
        One per column, all with the same hold period ``dt``.

    Attributes
    ----------
    force_response : ndarray, shape (4, n)
        :attr:`ExactStep.force_response` of each column [per N].
    mass : ndarray, shape (n,)
        ``M`` of each column [kg].

    Raises
    ------
    ValueError
        If ``steps`` is empty or the periods differ.

    Examples
    --------
    >>> from mt_gym.plant import PlantParams, exact_step
    >>> plants = [PlantParams(), PlantParams(mass=7.6)]
    >>> stacked = StackedExactStep([exact_step(p, 0.01) for p in plants])
    >>> x = np.tile([[0.05], [0.0], [0.0], [0.0], [0.0], [0.0]], (1, 2))
    >>> u = np.array([[0.3, 0.3], [0.0, 0.0]])
    >>> y = stacked.advance_columns(x, u)
    >>> bool(np.allclose(y[:, 1], exact_step(plants[1], 0.01)(x[:, 1], u[:, 1]), rtol=1e-13))
    True
    """

    def __init__(self, steps: Sequence[ExactStep]) -> None:
        if len(steps) == 0:
            raise ValueError("steps must hold at least one ExactStep")
        self.dt = steps[0].dt
        n = len(steps)
        # Each column's constants in one row, laid out for the compiled kernel: a reset
        # writes a few cache lines per plant, and the kernel reads them in one stream. The
        # numpy step reads them through the views below.
        self._constants = np.empty((n, _ROW))
        self.force_response = np.empty((4, n))
        self.mass = np.empty(n)
        self.set(np.arange(n), steps)

    @property
    def num_columns(self) -> int:
        return self.mass.shape[0]

    @property
    def _lam(self) -> NDArray[np.float64]:
        """λ, shape (4, n) (a view)."""
        return self._constants[:, _LAM].T

    @property
    def _exp_lam(self) -> NDArray[np.float64]:
        """e^{λh}, shape (4, n) (a view)."""
        return self._constants[:, _EXP_LAM].T

    @property
    def _rates(self) -> NDArray[np.float64]:
        """(c1, c2, c3) x muscle x column, shape (3, 2, n) (a view)."""
        return self._constants[:, _RATES].T.reshape(3, 2, -1)

    @property
    def _affine(self) -> NDArray[np.float64]:
        """``[A_d | C_φ | W]`` of each column, shape (n, 4, 14) (a view)."""
        return self._constants[:, _MAP].reshape(-1, 4, 14)

    def set(self, index: Sequence[int] | NDArray[np.intp], steps: Sequence[ExactStep]) -> None:
        """Replace the constants of columns ``index`` by those of ``steps`` (a sub-env reset)."""
        for s in steps:
            if s.dt != self.dt:
                raise ValueError(f"every step must have dt={self.dt!r}, got {s.dt!r}")
        if len(steps) == 0:
            return
        rates = [s.activation_rates for s in steps]
        self.set_constants(np.asarray(index, dtype=np.intp), StepConstants(
            eigenvalues=np.array([s.eigenvalues for s in steps]),
            exp_lam=np.array([s._exp_lam for s in steps]),
            activation_rates=tuple(np.array([r[k] for r in rates]) for k in range(3)),
            affine_map=np.array([s._affine_map for s in steps]),
            force_response=np.array([s.force_response for s in steps]),
            mass=np.array([s.params.mass for s in steps])))

    def set_constants(self, index: NDArray[np.intp], constants: StepConstants) -> None:
        """Replace the constants of columns ``index`` by ``constants`` (of as many plants, from
        :meth:`StepConstants.of <mt_gym.plant.zoh.StepConstants.of>` at this ``dt``): the
        batched form of :meth:`set`, with no :class:`ExactStep` per plant."""
        self._constants[index] = np.concatenate(
            (constants.eigenvalues, constants.exp_lam, *constants.activation_rates,
             constants.affine_map.reshape(-1, 56)), axis=1)
        self.force_response[:, index] = constants.force_response.T
        self.mass[index] = constants.mass

    def kernel_constants(self) -> NDArray[np.float64]:
        """Every column's constants laid out for the compiled kernel
        (:mod:`mt_gym.plant.compiled`), shape (n, 70): a row ``(λ (4), e^{λh} (4),
        (c1, c2, c3) x muscle (6), [A_d | C_φ | W] (4 x 14, row-major))`` per column."""
        return self._constants

    def advance_columns(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Advance states ``x`` (6, n) under excitations ``u`` (2, n) in [0, 1] by one period,
        column ``i`` with the plant of ``steps[i]``; returns a new (6, n) array."""
        c1, c2, c3 = self._rates
        return advance_columns(self.dt, self._lam, self._exp_lam, c1, c2, c3, self._affine, x, u)
