r"""The equilibrium and the linear modes of a policy's sampled closed loop, the first two steps
of its stability certificate (:mod:`mt_gym.analysis.certificate`).

1. **Equilibrium.** The discrete closed loop ``F(x) = Φ_h(x, u(x))`` (exact zero-order-hold
   step :class:`mt_gym.plant.ExactStep`, ``u(x)`` the controller's ``predict`` on the scaled
   observation of ``x``) is simulated from rest 1 mm off the target (the edge of the
   benchmark's success band; from the target itself a loop may rest on an unstable
   equilibrium for want of a perturbation), and ``F(x) = x`` is then solved
   from there (or from the target, if the simulation leaves the task's region) by
   :func:`scipy.optimize.root`. With ``u = 0`` eq. (14) rests anywhere along ``x̃1`` (its zero
   eigenvalue), so a policy may hold the mass off target; the offset ``x̃1*`` is reported.
2. **Linearisation.** ``∂F/∂x = Φ_x + Φ_u ∂u/∂x`` at ``x*``. The step is affine in ``x`` for
   fixed ``u``, so ``Φ_x`` is exact (differences of the step at unit states); ``Φ_u`` and the
   policy's derivative are central differences (the policy's through its observation scaling,
   normalisation and action map, i.e. through ``predict``), or the policy's gradient from a
   caller-supplied function (torch autograd for agents), checked against the differences.
   A controller that never co-activates acts through the signed excitation ``w = u1 - u2``
   (``u1 = max(w, 0)``, ``u2 = max(-w, 0)``: the agents' action map, the LQR's split and
   eqs. (16)-(17) with ``w = tanh(PD)``). Its equilibrium lies on the switch ``w = 0`` (rest
   needs ``F1 = F2``, hence ``a1 = a2`` and, without co-activation, ``u = 0``), so there are two
   linear modes, one per side, as in eq. (22):

   .. math:: A_1 = \Phi_x + \Phi_{u,1} \nabla w, \qquad A_2 = \Phi_x - \Phi_{u,2} \nabla w.

Both are numerical to round-off (the derivatives and the root); what is proved is said in
:mod:`mt_gym.analysis.certificate`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import root

from ..plant import PlantParams, exact_step
from ..task import (
    TerminationLimits,
    is_terminated,
    observation_bounds,
    observation_scale,
    to_observation,
)

__all__ = ["GRADIENT_AGREEMENT", "MEMORY_REASON", "SETTLE_FROM", "SETTLE_TIME", "closed_loop_map"]


#: Switching structures: ``signed`` (two modes, one per side of ``w = u1 - u2 = 0``) and
#: ``smooth`` (one mode: ``u`` differentiable at the equilibrium).
SIGNED, SMOOTH = "signed", "smooth"
#: Largest ``|w(x*)|`` counted as on the switch: the float32 policies' rounding, far below any
#: excitation that moves the plant.
SWITCH_TOLERANCE = 1e-6
#: Simulated time [s] and start error at rest [m] of the simulation that seeds the root solve.
SETTLE_TIME, SETTLE_FROM = 10.0, 1e-3
#: Largest ``max |F(x*) - x*| / scale`` accepted as an equilibrium: a hundred times the float32
#: policies' rounding.
EQUILIBRIUM_TOLERANCE = 1e-5
#: Largest relative disagreement (max norm, observation units) of a supplied gradient with
#: central differences at the default ``rel_step``, beyond which the linearisation is not
#: proved. The central difference of a step ``h`` (``rel_step = 1e-3`` of each observation's
#: scale) errs by truncation, ``h² |∂³w| / 6``, about 2e-7 of ``|∂w|`` for a network whose
#: observation-unit curvature is of order one, and by the float32 rounding of the policy's
#: output, about ``ε32 s / h`` with ``ε32 = 6e-8`` and ``s`` the size of the network's
#: hidden terms: a few 1e-5 of the gradient (the shipped tanh-network agents agree to 1e-5
#: to 9e-5). A larger disagreement means that the policy is not differentiable within
#: ``±h`` of ``x*`` (a ReLU kink) or that the supplied gradient is wrong; in either case the
#: modes are not those of the loop.
GRADIENT_AGREEMENT = 1e-4

#: The start of the reason a controller with memory (``remembers``: an agent that observes
#: the excitations it applied last) gets no certificate: its loop's state is ``(x, u_prev)``,
#: and a map ``F(x)`` of the plant's state alone would certify another loop.
MEMORY_REASON = "the policy observes the excitations it applied last"

Array = NDArray[np.float64]
GradientFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]



def closed_loop_map(
    controller: Any,
    params: PlantParams,
    control_dt: float,
    limits: TerminationLimits | None = None,
) -> Callable[[ArrayLike], Array]:
    """``F(x) = Φ_h(x, clip(u(x), 0, 1))``: one env step of ``controller``, batched (..., 6).

    ``u(x)`` is ``controller.predict`` on the env's observation of ``x`` (scaled, clipped into
    the observation space, float32: :func:`mt_gym.task.to_observation`).
    """
    stepper = exact_step(params, float(control_dt))
    scale = observation_scale(params)
    high = observation_bounds(limits or TerminationLimits())

    def F(x: ArrayLike) -> Array:
        x = np.asarray(x, dtype=np.float64)
        u, _ = controller.predict(to_observation(x, scale, high), deterministic=True)
        return stepper(x, np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0))

    return F



def raw_excitations(controller: Any, x: Array, scale: Array) -> Array:
    # Unclipped observations: at the activation bound a = 0 a central difference must see the
    # policy's smooth extension (its one-sided derivative from a >= 0), not the clip.
    u, _ = controller.predict((np.atleast_2d(x) / scale).astype(np.float32), deterministic=True)
    return np.asarray(u, dtype=np.float64).reshape(-1, 2)


def central_differences(fn: Callable[[Array], Array], x: Array, steps: Array) -> Array:
    """``∂fn/∂x`` (rows of fn's output, columns of x) by central differences, one batch."""
    n = x.size
    E = np.diag(steps)
    out = fn(np.vstack((x + E, x - E)))
    return ((out[:n] - out[n:]) / (2.0 * steps[:, None])).T


def linear_modes(controller: Any, x: Array, structure: str, params: PlantParams, control_dt: float,
           gradient: GradientFn | None, rel_step: float,
           ) -> tuple[list[Array], str, float]:
    """Linear modes at ``x`` (module docstring, item 2), the gradient's source and discrepancy."""
    stepper = exact_step(params, control_dt)
    scale = observation_scale(params)
    u = np.clip(raw_excitations(controller, x, scale)[0], 0.0, 1.0)
    # Affine in x for fixed u: the unit-state differences are the exact Jacobian.
    base = stepper(np.zeros(6), u)
    Phi_x = (stepper(np.eye(6), u) - base).T
    du = 1e-6
    Phi_u = central_differences(lambda U: stepper(np.broadcast_to(x, (len(U), 6)), U), u,
                                 np.full(2, du))
    steps = rel_step * scale
    method, discrepancy = "central differences", math.nan
    if structure == SIGNED:
        grad = central_differences(
            lambda X: (lambda U: U[:, :1] - U[:, 1:])(raw_excitations(controller, X, scale)),
            x, steps)[0]
        if gradient is not None:
            exact = np.asarray(gradient((x / scale).astype(np.float32)), dtype=np.float64) / scale
            # compared in observation units, where all entries are commensurate
            discrepancy = float(np.abs((exact - grad) * scale).max()
                                / max(np.abs(exact * scale).max(), 1e-300))
            method = f"{getattr(gradient, '__name__', 'supplied gradient')} " \
                     f"(central differences agree to {discrepancy:.1e})"
            grad = exact
        w = u[0] - u[1]
        if abs(w) <= SWITCH_TOLERANCE:
            modes = [Phi_x + np.outer(Phi_u[:, 0], grad), Phi_x - np.outer(Phi_u[:, 1], grad)]
        else:
            side = 0 if w > 0 else 1
            modes = [Phi_x + (1 - 2 * side) * np.outer(Phi_u[:, side], grad)]
        return modes, method, discrepancy
    Ju = central_differences(lambda X: raw_excitations(controller, X, scale), x, steps)
    return [Phi_x + Phi_u @ Ju], method, discrepancy


def switching_structure(controller: Any, x: Array, scale: Array, rng: np.random.Generator) -> str:
    """``signed`` if the controller never co-activates near ``x`` (nor at it)."""
    cloud = x + scale * rng.normal(0.0, 0.05, (256, 6))
    cloud[:, 4:] = np.abs(cloud[:, 4:])
    u = raw_excitations(controller, np.vstack((x, cloud)), scale)
    return SIGNED if np.all(u[:, 0] * u[:, 1] == 0.0) else SMOOTH


def find_equilibrium(F: Callable[[ArrayLike], Array], jac: Callable[[Array], Array],
                 start: Array, target: Array, scale: Array, n_steps: int, params: PlantParams,
                 limits: TerminationLimits, n_newton: int = 8,
                 ) -> tuple[Array, float, tuple[float, float]]:
    """Fixed point of ``F`` (module docstring, item 1), its residual in observation units and
    the range of ``x̃1`` over the last tenth of the simulation (NaN if it left the task)."""
    x = start.copy()
    tail: list[float] = []
    for k in range(n_steps):
        nxt = F(x)
        if not np.all(np.isfinite(nxt)) or is_terminated(nxt, params, limits):
            tail = [math.nan]
            break
        x = nxt
        if k >= n_steps - max(1, n_steps // 10):
            tail.append(float(x[0]))
    best, best_res = np.full(6, np.nan), math.inf
    for guess in (x, target):
        def G(y: Array) -> tuple[Array, Array]:
            xs = y * scale
            return (F(xs) - xs) / scale, (jac(xs) - np.eye(6)) * scale[None, :] / scale[:, None]

        y = root(G, guess / scale, jac=True, method="hybr", options={"xtol": 1e-13}).x
        # hybr can stall at the switch; Newton steps on the active mode finish the job (to the
        # float32 policies' rounding, about 1e-7 in observation units).
        for _ in range(n_newton):
            if not np.all(np.isfinite(y)):
                break
            g, J = G(y)
            res = float(np.abs(g).max())
            if res < best_res:
                best, best_res = y * scale, res
            try:
                y = y - np.linalg.solve(J, g)
            except np.linalg.LinAlgError:  # a singular Jacobian (a mode's fixed-point set)
                break
        if best_res < 1e-9:
            break
    return best, best_res, (min(tail), max(tail))

