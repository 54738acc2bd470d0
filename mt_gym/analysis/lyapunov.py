r"""A common quadratic Lyapunov function of the switched loop (22), eqs. (20), (21), (25).

The paper found ``V(x) = xᵀPx`` with SOSTOOLS; a quadratic ``V`` is the degree-2 case of that
sum-of-squares program, i.e. the linear matrix inequalities

.. math::

    P \succ 0, \qquad A_i^\top P + P A_i \prec 0, \quad i = 1, 2.

In the paper's units the problem is badly conditioned: forces are ~1e2 N, the error ~1e-2 m and
the rates span 0.1 to 1362 1/s, so ``P`` has entries from 1e-8 to 1 (eq. 26). The LMI is
therefore solved for the balanced matrices ``Ã_i = D^{-1} A_i D`` (``x = D z``, ``D`` diagonal),
and the answer is checked afterwards with plain eigenvalues, not by the solver's status.

The same holds for a sampled loop ``x_{k+1} = A_i x_k`` with period ``h`` (``dt``), where the
inequalities are ``A_iᵀPA_i - ρ²P ≺ 0``: :func:`common_discrete_lyapunov` finds the smallest
``ρ`` by bisection and :func:`verify_lyapunov` with ``dt`` checks it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eigh, eigvalsh, matrix_balance

from .stability import decay_rate

__all__ = ["LyapunovCertificate", "common_discrete_lyapunov", "common_lyapunov",
           "max_certified_decay", "verify_lyapunov", "paper_lyapunov_matrix"]

#: Eigenvalues are trusted only beyond this multiple of round-off, ``eps * ||M||``.
ROUNDOFF_FACTOR = 1e4


@dataclass(frozen=True)
class LyapunovCertificate:
    r"""Independent check that ``V(x) = xᵀPx`` is a common Lyapunov function of ``{A_i}``.

    All margins are computed in the scaled coordinates ``z = D^{-1} x``, where
    ``P̃ = D P D`` and ``Q̃_i = D (A_iᵀP + PA_i) D`` (``D (A_iᵀPA_i - P) D`` for a sampled loop,
    :attr:`dt` set); congruence keeps their signs.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        ``P`` in physical coordinates (units make ``V`` dimensionless).
    scale : ndarray, shape (n,)
        Diagonal ``D`` [state units].
    p_min_eig : float
        ``λmin(P̃) / λmax(P̃)`` [-]; positive means ``P ≻ 0``.
    lmi_max_eig : tuple of float
        ``λmax(Q̃_i) / ||Q̃_i||₂`` for each ``A_i`` [-]; negative means ``A_iᵀP + PA_i ≺ 0``.
    certified_decay_rate : float
        Largest ``γ`` [1/s] with ``V̇ <= -2γV`` along every ``ẋ = A_i x``:
        ``γ = -max_i λmax(P̃^{-1} Q̃_i) / 2``; for a sampled loop the largest ``γ`` with
        ``V(x_{k+1}) <= e^{-2γh} V(x_k)``: ``γ = -ln max_i λmax(P̃^{-1} Ã_iᵀP̃Ã_i) / (2h)``.
    tolerance : float
        Each margin must exceed this (relative) value for the certificate to hold [-].
    solver_status : str
        What the LMI solver said, for information only (``"given"`` for a supplied ``P``).
    dt : float or None
        Sampling period ``h`` [s] of discrete-time ``A_i``; ``None`` for continuous time.
    """

    P: NDArray[np.float64]
    scale: NDArray[np.float64]
    p_min_eig: float
    lmi_max_eig: tuple[float, ...]
    certified_decay_rate: float
    tolerance: float
    solver_status: str
    dt: float | None = None

    @property
    def verified(self) -> bool:
        """True only if ``P ≻ 0`` and every ``A_iᵀP + PA_i ≺ 0`` beyond :attr:`tolerance`."""
        return bool(
            np.all(np.isfinite(self.P))
            and self.p_min_eig > self.tolerance
            and all(m < -self.tolerance for m in self.lmi_max_eig)
            and self.certified_decay_rate > 0.0
        )

    @property
    def contraction(self) -> float:
        """Certified ``max_i sqrt(V(A_i x) / V(x))`` [-], ``e^{-γh}``, of a sampled loop."""
        if self.dt is None:
            raise ValueError("contraction is defined for a discrete-time certificate (dt set)")
        return float(np.exp(-self.certified_decay_rate * self.dt))

    @property
    def condition_number(self) -> float:
        """``λmax(P̃) / λmin(P̃)`` [-] (``inf`` if ``P̃`` is not positive definite)."""
        return 1.0 / self.p_min_eig if self.p_min_eig > 0.0 else float("inf")

    def V(self, x: ArrayLike) -> NDArray[np.float64]:
        """``V(x) = xᵀPx`` [-], batched over leading axes of ``x`` (..., n)."""
        x = np.asarray(x, dtype=np.float64)
        return np.einsum("...i,ij,...j->...", x, self.P, x)


def balancing_scale(As: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Diagonal ``D`` (powers of two) that balances the sum of ``|A_i|`` [state units].

    Examples
    --------
    >>> balancing_scale([np.array([[-1.0, 1e4], [0.0, -2.0]])]).tolist()
    [1024.0, 0.125]
    """
    total = sum(np.abs(np.asarray(A, dtype=np.float64)) for A in As)
    _, (scale, _) = matrix_balance(total, permute=False, separate=True)
    return np.asarray(scale, dtype=np.float64)


def _default_scale(As: Sequence[NDArray[np.float64]], dt: float | None) -> NDArray[np.float64]:
    # A sampled A_i is close to I; its generator (A_i - I)/h carries the scales to balance.
    return balancing_scale(As if dt is None else [A - np.eye(A.shape[0]) for A in As])


def verify_lyapunov(
    P: ArrayLike,
    As: Sequence[ArrayLike],
    *,
    scale: ArrayLike | None = None,
    tolerance: float | None = None,
    solver_status: str = "given",
    dt: float | None = None,
) -> LyapunovCertificate:
    r"""Check with plain eigenvalues whether ``xᵀPx`` is a common Lyapunov function, eqs. (20)-(21).

    Parameters
    ----------
    P : array_like, shape (n, n)
        Candidate matrix in physical coordinates; symmetrised before checking.
    As : sequence of array_like, shape (n, n)
        The subsystem matrices ``A_i``.
    scale : array_like, shape (n,), optional
        Diagonal scaling ``D`` used for the check; :func:`balancing_scale` by default.
    tolerance : float, optional
        Relative margin each eigenvalue must clear; ``ROUNDOFF_FACTOR * eps`` by default, so that
        a sign is accepted only well beyond floating-point round-off.
    dt : float, optional
        Sampling period [s] if the ``A_i`` are discrete-time (``x_{k+1} = A_i x_k``); the test
        is then ``A_iᵀPA_i - P ≺ 0``.

    Returns
    -------
    LyapunovCertificate

    Examples
    --------
    >>> A = np.array([[-1.0, 0.0], [0.0, -2.0]])
    >>> verify_lyapunov(np.eye(2), [A]).verified
    True
    >>> verify_lyapunov(np.diag([1.0, -1.0]), [A]).verified
    False
    >>> c = verify_lyapunov(np.eye(2), [np.diag([0.5, -0.25])], dt=0.1)
    >>> c.verified, round(c.contraction, 6)
    (True, 0.5)
    """
    mats = [np.asarray(A, dtype=np.float64) for A in As]
    Pa = np.asarray(P, dtype=np.float64)
    P_sym = 0.5 * (Pa + Pa.T)
    if dt is not None and (not np.isfinite(dt) or dt <= 0.0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    D = _default_scale(mats, dt) if scale is None else np.asarray(scale, dtype=np.float64)
    tol = ROUNDOFF_FACTOR * np.finfo(float).eps if tolerance is None else float(tolerance)
    Pt = D[:, None] * P_sym * D[None, :]
    if not np.all(np.isfinite(Pt)):
        return LyapunovCertificate(P_sym, D, -np.inf, (np.inf,) * len(mats), -np.inf, tol,
                                   solver_status, dt)
    p_eigs = eigvalsh(Pt)
    p_min = float(p_eigs[0] / max(abs(p_eigs[-1]), np.finfo(float).tiny))
    lmi, rates = [], []
    for A in mats:
        At = A * D[None, :] / D[:, None]
        Qt = At.T @ Pt + Pt @ At if dt is None else At.T @ Pt @ At - Pt
        Qt = 0.5 * (Qt + Qt.T)
        q = eigvalsh(Qt)
        lmi.append(float(q[-1] / max(np.abs(q).max(), np.finfo(float).tiny)))
        if p_min > 0.0:
            top = float(eigh(Qt, Pt, eigvals_only=True)[-1])
            if dt is None:
                rates.append(-0.5 * top)
            else:  # λmax(P̃⁻¹ÃᵀP̃Ã) = 1 + top, the factor V(Ax)/V(x) at worst
                rates.append(-0.5 * float(np.log1p(top)) / dt if top > -1.0 else np.inf)
    gamma = min(rates) if len(rates) == len(mats) else -np.inf
    return LyapunovCertificate(P_sym, D, p_min, tuple(lmi), gamma, tol, solver_status, dt)


def _solve_lmi(Ats: Sequence[NDArray[np.float64]],
               lmi: Callable[[NDArray[np.float64], Any], Any]) -> tuple[Any, str]:
    """The balanced ``P̃`` with ``I <= P̃ <= t I``, ``t`` least, such that
    ``sym(lmi(Ã_i, P̃)) <= -I`` for every ``Ã_i`` (Clarabel), or ``None``; and the solver
    status. The caller verifies ``P`` with plain eigenvalues, never trusting the status."""
    import cvxpy as cp

    n = Ats[0].shape[0]
    eye = np.eye(n)
    Pt = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [Pt >> eye, Pt << t * eye]
    for At in Ats:
        expr = lmi(At, Pt)
        cons.append(0.5 * (expr + expr.T) << -eye)
    prob = cp.Problem(cp.Minimize(t), cons)
    try:
        with warnings.catch_warnings():
            # "inaccurate" is common on these badly scaled LMIs; the eigenvalue check decides.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        return None, f"solver error: {exc}"
    status = str(prob.status)
    if Pt.value is None or prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return None, status
    return Pt.value, status


def common_lyapunov(
    As: Sequence[ArrayLike],
    *,
    decay_fraction: float = 0.5,
    scale: ArrayLike | None = None,
    fallback: bool = True,
) -> LyapunovCertificate:
    r"""Solve the LMI for a common quadratic Lyapunov function of ``ẋ = A_i x``, eq. (25).

    In the scaled coordinates ``z = D^{-1}x`` the semidefinite program

    .. math::

        \min_{\tilde P, t}\ t \quad\text{s.t.}\quad
        I \preceq \tilde P \preceq t I, \qquad
        \tilde A_i^\top \tilde P + \tilde P \tilde A_i + 2\gamma \tilde P \preceq -I,

    is solved with cvxpy/Clarabel for ``γ = decay_fraction · min_i decay(A_i)``; minimising the
    condition number ``t`` keeps ``P`` away from singular. If that is infeasible it is retried
    with ``γ = 0`` (unless ``fallback`` is false). ``P = D^{-1} P̃ D^{-1}`` is then checked by
    :func:`verify_lyapunov`.

    Parameters
    ----------
    As : sequence of array_like, shape (n, n)
    decay_fraction : float
        Fraction in [0, 1) of the worst subsystem decay rate asked of ``V`` [-].
    scale : array_like, shape (n,), optional
        Diagonal scaling ``D``; :func:`balancing_scale` by default.
    fallback : bool
        Retry with ``γ = 0`` if the requested decay cannot be certified.

    Returns
    -------
    LyapunovCertificate
        Check its :attr:`~LyapunovCertificate.verified`, never the solver status.

    Raises
    ------
    ValueError
        If ``decay_fraction`` is not in [0, 1).

    Examples
    --------
    >>> A1 = np.array([[-1.0, 1.0], [0.0, -1.0]]); A2 = A1.T
    >>> cert = common_lyapunov([A1, A2])
    >>> cert.verified, round(cert.certified_decay_rate, 2) >= 0.25
    (True, True)
    """
    if not 0.0 <= decay_fraction < 1.0:
        raise ValueError(f"decay_fraction must lie in [0, 1), got {decay_fraction!r}")
    mats = [np.asarray(A, dtype=np.float64) for A in As]
    n = mats[0].shape[0]
    D = balancing_scale(mats) if scale is None else np.asarray(scale, dtype=np.float64)
    Ats = [A * D[None, :] / D[:, None] for A in mats]
    # LMIs only mean something for Hurwitz subsystems; asking a decay of unstable ones is moot.
    gammas = [decay_fraction * max(decay_rate(mats), 0.0)]
    if fallback and decay_fraction > 0:
        gammas.append(0.0)
    status = "not solved"
    for gamma in gammas:
        def lmi(At: NDArray[np.float64], Pt: Any, g: float = gamma) -> Any:
            return At.T @ Pt + Pt @ At + 2.0 * g * Pt

        Pt, status = _solve_lmi(Ats, lmi)
        if Pt is not None:
            P = Pt / D[:, None] / D[None, :]
            cert = verify_lyapunov(P, mats, scale=D, solver_status=f"{status} (gamma={gamma:.4g})")
            if cert.verified:
                return cert
    return LyapunovCertificate(np.full((n, n), np.nan), D, -np.inf, (np.inf,) * len(mats),
                               -np.inf, ROUNDOFF_FACTOR * np.finfo(float).eps, status)


def max_certified_decay(
    As: Sequence[ArrayLike],
    *,
    rtol: float = 1e-4,
    scale: ArrayLike | None = None,
) -> LyapunovCertificate:
    r"""The verified common Lyapunov function of largest certified decay rate ``γ``.

    Bisects the ``decay_fraction`` of :func:`common_lyapunov` in ``[0, 1)`` until the bracket
    is narrower than ``rtol``, keeping the verified certificate of largest
    :attr:`~LyapunovCertificate.certified_decay_rate`. No quadratic ``V`` can certify more than
    the worst decay rate ``α`` of the ``A_i`` (``V̇ <= -2γV`` along an eigenvector forces
    ``Re λ <= -γ``), so ``γ / α`` is at most 1. For eq. (22) the supremum is ``α`` itself: in
    difference coordinates (:func:`~mt_gym.analysis.stability.difference_form`) both ``A_i``
    are one LTI system ``A_z`` feeding the sums, which decay on their own at 20 and 1342.6
    1/s, so ``V = zᵀP_z z + ε σᵀP_σ σ`` with ``P_z`` a Lyapunov matrix of ``A_z + γI`` and
    ``ε`` small certifies every ``γ < α``. The bisection ends where the LMI's conditioning
    (``P`` nearly singular as ``γ → α``) stops the solver.

    Parameters
    ----------
    As : sequence of array_like, shape (n, n)
    rtol : float
        Width of the final bracket of ``decay_fraction`` [-].
    scale : array_like, shape (n,), optional
        Diagonal scaling ``D``; :func:`balancing_scale` by default.

    Returns
    -------
    LyapunovCertificate
        Not verified if no ``γ >= 0`` could be certified.

    Examples
    --------
    >>> A = np.array([[-1.0, 0.0], [0.0, -2.0]])
    >>> round(max_certified_decay([A]).certified_decay_rate, 2)
    1.0
    """
    best = common_lyapunov(As, decay_fraction=0.0, scale=scale)
    if not best.verified:
        return best
    lo, hi = 0.0, 1.0
    while hi - lo > rtol:
        mid = 0.5 * (lo + hi)
        cert = common_lyapunov(As, decay_fraction=mid, scale=scale, fallback=False)
        if cert.verified:
            lo = mid
            if cert.certified_decay_rate > best.certified_decay_rate:
                best = cert
        else:
            hi = mid
    return best


def common_discrete_lyapunov(
    As: Sequence[ArrayLike],
    dt: float,
    *,
    scale: ArrayLike | None = None,
    n_bisect: int = 14,
    decay: float | None = None,
) -> LyapunovCertificate:
    r"""Common quadratic Lyapunov function of ``x_{k+1} = A_i x_k`` with the largest decay.

    In the scaled coordinates ``z = D^{-1}x`` the feasibility problem

    .. math::

        \min_{\tilde P, t}\ t \quad\text{s.t.}\quad
        I \preceq \tilde P \preceq t I, \qquad
        \big(\tilde A_i^\top \tilde P \tilde A_i - e^{-2\gamma h} \tilde P\big) / h \preceq -I,

    the discrete analogue of :func:`common_lyapunov` (to first order in ``h`` the same LMI), is
    solved with cvxpy/Clarabel for ``γ = 0`` and then bisected on ``γ`` in
    ``[0, -ln max_i ρ(A_i) / h)``, a ``γ`` counting as feasible only if the solver's ``P``
    passes :func:`verify_lyapunov`. The best verified ``P`` is returned; its decay rate is
    the one the eigenvalue check certifies, not the bisection's ``γ``.

    Parameters
    ----------
    As : sequence of array_like, shape (n, n)
        Discrete-time closed-loop matrices.
    dt : float
        Sampling period ``h`` [s].
    scale : array_like, shape (n,), optional
        Diagonal scaling ``D``; by default :func:`balancing_scale` of the ``A_i - I``.
    n_bisect : int
        Bisection steps on ``γ``.
    decay : float, optional
        Solve for this ``γ`` [1/s] only, without bisection (a better-conditioned ``P`` than the
        fastest one, e.g. for a region estimate).

    Returns
    -------
    LyapunovCertificate
        With :attr:`~LyapunovCertificate.dt` set; not verified if no ``γ >= 0`` was feasible
        (some ``A_i`` not Schur, or no common quadratic function).

    Examples
    --------
    >>> A1 = np.array([[0.9, 0.1], [0.0, 0.9]]); A2 = A1.T
    >>> cert = common_discrete_lyapunov([A1, A2], 0.01)
    >>> cert.verified, bool(0.9 < cert.contraction < 1.0)
    (True, True)
    """
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    mats = [np.asarray(A, dtype=np.float64) for A in As]
    n = mats[0].shape[0]
    D = _default_scale(mats, dt) if scale is None else np.asarray(scale, dtype=np.float64)
    Ats = [A * D[None, :] / D[:, None] for A in mats]
    radius = max(float(np.abs(np.linalg.eigvals(A)).max()) for A in mats)
    failed = LyapunovCertificate(np.full((n, n), np.nan), D, -np.inf, (np.inf,) * len(mats),
                                 -np.inf, ROUNDOFF_FACTOR * np.finfo(float).eps, "not solved", dt)

    status = "not solved"

    def solve(gamma: float) -> LyapunovCertificate | None:
        nonlocal status
        rho2 = float(np.exp(-2.0 * gamma * dt))
        Pt, status = _solve_lmi(Ats, lambda At, Pt: (At.T @ Pt @ At - rho2 * Pt) / dt)
        if Pt is None:
            return None
        cert = verify_lyapunov(Pt / D[:, None] / D[None, :], mats, scale=D, dt=dt,
                               solver_status=f"{status} (gamma={gamma:.6g})")
        if not cert.verified:
            status = f"{status} but the eigenvalue check failed"
        return cert if cert.verified else None

    if radius >= 1.0:
        return replace(failed, solver_status=f"not solved: spectral radius {radius:.6g} >= 1")
    if decay is not None:
        return solve(float(decay)) or replace(failed, solver_status=f"{status} at gamma = "
                                                                    f"{decay:.6g}")
    best = solve(0.0)
    if best is None:
        return replace(failed, solver_status=f"{status} at gamma = 0")
    lo, hi = 0.0, -np.log(radius) / dt
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        cert = solve(mid)
        if cert is None:
            hi = mid
        else:
            lo = mid
            if cert.certified_decay_rate > best.certified_decay_rate:
                best = cert
    return best


def paper_lyapunov_matrix(p36_sign: float = -1.0, p55: float = 0.82876) -> NDArray[np.float64]:
    r"""``P`` of eq. (26), read from the damaged text as well as it allows.

    The printed matrix lists ``2 P_ij`` off the diagonal. Two entries cannot be read
    unambiguously: column 5 (so ``P_55``) is lost, and ``P_36`` is printed with a minus sign in
    column 3 and a plus sign in row 3 of column 6. By the mirror symmetry of the two identical
    actuators (``P_11..P_22`` and ``P_33 ≈ P_44`` match, ``P_35 = P_46``, ``P_36 = P_45``) the
    readings ``P_55 = P_66 = 0.82876`` and ``P_36 = P_45 = -0.24376e-3/2`` are the default.

    Parameters
    ----------
    p36_sign : float
        Sign (+1 or -1) read for ``P_36`` (1-based indices, as in the paper) [-].
    p55 : float
        Value read for ``P_55`` [-].

    Returns
    -------
    ndarray, shape (6, 6)

    Examples
    --------
    >>> P = paper_lyapunov_matrix()
    >>> bool(np.allclose(P, P.T)), float(round(P[0, 1], 5))
    (True, -0.21327)
    """
    half = 0.5
    P = np.zeros((6, 6))
    upper = {
        (0, 1): -0.42654 * half,
        (0, 2): -0.85872e-4 * half,
        (0, 3): 0.85872e-4 * half,
        (0, 4): -0.56896 * half,
        (0, 5): 0.56896 * half,
        (1, 2): 0.18277e-3 * half,
        (1, 3): -0.18277e-3 * half,
        (1, 4): 1.229 * half,
        (1, 5): -1.229 * half,
        (2, 3): -0.44717e-7 * half,
        (2, 4): 0.23565e-3 * half,
        (2, 5): np.sign(p36_sign) * 0.24376e-3 * half,
        (3, 4): -0.24376e-3 * half,
        (3, 5): 0.23565e-3 * half,
        (4, 5): -1.6516 * half,
    }
    for (i, j), v in upper.items():
        P[i, j] = P[j, i] = v
    P[np.diag_indices(6)] = [0.20831, 0.46856, 0.58872e-7, 0.58871e-7, p55, 0.82876]
    return P
