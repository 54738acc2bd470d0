r"""Float64 arithmetic that gives the same bits on every x86-64 CPU.

Every closed loop of mt_gym is computed from a few constants: the exact step's eigen-
decomposition (:class:`mt_gym.plant.zoh.StepConstants`), the LQR's discretisation and Riccati
solution, the randomised plants' factors. Computed by LAPACK and BLAS, they depend on the CPU:
OpenBLAS picks its kernels at load time (with or without FMA, with another blocking and order of
summation), and numpy's ``exp`` and ``log`` have AVX-512 versions that round differently from
the C library's. The differences are of an ulp, but a controller that switches at ``w = 0``
amplifies an ulp into another trajectory.

The functions here use only IEEE ``+ - * /``, ``sqrt``, comparisons and exact operations
(``rint``, ``ldexp``, ``frexp``), each as one numpy call on whole arrays, in a fixed order
that does not depend on the batch: each is correctly rounded whatever the instruction set, so
each result is the same on x86-64-v2, v3 and v4 and alone as in a batch. numpy never contracts
two of its calls into an FMA. They are meant for small matrices and for constants computed once;
they are accurate to a few ulps (the tests compare them with scipy and LAPACK).

The exponential is the compiled kernel's (``mt_gym/plant/_kernel_core.h``, ``kernel_exp``),
operation for operation, so the two give the same bits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["cos", "dare", "dot", "eigh3", "exp", "expm", "expm1", "exprel", "inv", "log",
           "matmul", "sin", "solve", "tanh"]

_SHIFTER = float.fromhex("0x1.8p52")
_INV_LN2 = float.fromhex("0x1.71547652b82fep0")
_LN2_HI = float.fromhex("0x1.62e42fee00000p-1")
_LN2_LO = float.fromhex("0x1.a39ef35793c76p-33")
#: 1/13!, 1/12!, ..., 1/2!, 1, 1: e^r's Taylor coefficients as the kernel writes them.
_EXP_TAYLOR = (1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0,
               1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0,
               1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0)


def exp(x: ArrayLike) -> NDArray[np.float64]:
    """``e^x`` as the compiled kernel computes it: bit for bit, about 1 ulp from the true value.

    ``x = k ln2 + r`` with ``|r| <= ln2/2`` (Cody and Waite's two-part ``ln2``), ``e^r`` by its
    Taylor series to ``r^13``, times ``2^k``. ``x`` is clamped to [-708, 708].

    >>> import math
    >>> bool(abs(float(exp(1.0)) - math.e) <= 4.5e-16)
    True
    """
    x = np.clip(np.asarray(x, dtype=np.float64), -708.0, 708.0)
    t = x * _INV_LN2 + _SHIFTER
    k = t - _SHIFTER
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = np.full_like(r, _EXP_TAYLOR[0])
    for c in _EXP_TAYLOR[1:]:
        p = p * r + c
    # 2^k exactly, as the kernel builds it in the exponent bits (k in [-1022, 1022] here).
    return p * np.ldexp(1.0, k.astype(np.int64))


def exp_float(x: float) -> float:
    """:func:`exp` on one Python float (the same bits, without numpy's per-call cost)."""
    x = -708.0 if x < -708.0 else (708.0 if x > 708.0 else x)
    t = x * _INV_LN2 + _SHIFTER
    k = t - _SHIFTER
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = _EXP_TAYLOR[0]
    for c in _EXP_TAYLOR[1:]:
        p = p * r + c
    return p * math.ldexp(1.0, int(k))


#: 1/17!, 1/16!, ..., 1/2!, 1: the Taylor coefficients of ``exprel`` below ``|z| = 0.5``
#: (truncation below 1e-21 there), highest first.
_EXPREL_SERIES = tuple(1.0 / float(math.factorial(n)) for n in range(17, 0, -1))


def exprel(z: ArrayLike) -> NDArray[np.float64]:
    """``(e^z - 1) / z``, 1 at ``z = 0``: the series below ``|z| = 0.5``, the quotient above it.

    >>> float(exprel(0.0)), bool(abs(float(exprel(1e-3)) - 1.000500166708342) < 1e-15)
    (1.0, True)
    """
    z = np.asarray(z, dtype=np.float64)
    small = np.abs(z) < 0.5
    p = np.full_like(z, _EXPREL_SERIES[0])
    for c in _EXPREL_SERIES[1:]:
        p = p * z + c
    with np.errstate(divide="ignore", invalid="ignore"):
        quotient = (exp(z) - 1.0) / z
    return np.where(small, p, quotient)


def expm1(x: ArrayLike) -> NDArray[np.float64]:
    """``e^x - 1``: the series below ``|x| = 0.5`` (:func:`exprel` times ``x``), ``exp(x) - 1``
    above it, to a few ulps."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(np.abs(x) < 0.5, x * exprel(x), exp(x) - 1.0)


def _expm1_float(x: float) -> float:
    """:func:`expm1` on one Python float: the same operations, so the same bits."""
    if abs(x) < 0.5:
        p = _EXPREL_SERIES[0]
        for c in _EXPREL_SERIES[1:]:
            p = p * x + c
        return x * p
    return exp_float(x) - 1.0


def tanh(x: ArrayLike) -> NDArray[np.float64]:
    """``tanh x = -expm1(-2|x|) / (expm1(-2|x|) + 2)`` with the sign of ``x``, to a few ulps.

    >>> bool(abs(float(tanh(0.5)) - 0.46211715726000974) < 2e-16), float(tanh(-50.0))
    (True, -1.0)
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size <= 4:  # a controller's one observation: floats, without numpy's per-call cost
        values = []
        for v in x.ravel().tolist():
            mv = _expm1_float(-2.0 * abs(v))
            values.append(math.copysign(-mv / (mv + 2.0), v))
        return np.array(values).reshape(x.shape)
    m = expm1(-2.0 * np.abs(x))
    return np.copysign(-m / (m + 2.0), x)


#: pi/2 in three parts of 33 bits (fdlibm's pio2_1, pio2_2, pio2_3): ``k`` times each is exact
#: for ``|k| < 2^20``, so the reduced argument is exact to about 1e-25 there.
_PIO2 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21)
_INV_PIO2 = 6.36619772367581382433e-01
#: -1/3!, 1/5!, ..., -1/23! and -1/2!, 1/4!, ..., 1/22!: Taylor coefficients on |r| <= pi/4
#: (truncation below 2e-25), highest first, as the kernel writes them.
_SIN_TAYLOR = tuple((-1.0 if n % 2 else 1.0) / float(math.factorial(2 * n + 1))
                    for n in range(11, 0, -1))
_COS_TAYLOR = tuple((-1.0 if n % 2 else 1.0) / float(math.factorial(2 * n))
                    for n in range(11, 0, -1))


def _reduce(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                             NDArray[np.int64]]:
    """``sin r``, ``cos r`` and the quadrant ``k mod 4`` of ``x = k pi/2 + r``."""
    t = x * _INV_PIO2 + _SHIFTER
    k = t - _SHIFTER
    r = ((x - k * _PIO2[0]) - k * _PIO2[1]) - k * _PIO2[2]
    r2 = r * r
    ps = np.full_like(r, _SIN_TAYLOR[0])
    pc = np.full_like(r, _COS_TAYLOR[0])
    for a, b in zip(_SIN_TAYLOR[1:], _COS_TAYLOR[1:], strict=True):
        ps = ps * r2 + a
        pc = pc * r2 + b
    return r + r * (r2 * ps), 1.0 + r2 * pc, k.astype(np.int64) & 3


def sin(x: ArrayLike) -> NDArray[np.float64]:
    """``sin x`` as the compiled kernel computes it (``kernel_sincos``): the argument reduced by
    ``pi/2`` (Cody and Waite, three parts), then Taylor series on ``|r| <= pi/4``. About 1 ulp
    for ``|x| < 1e6``; the same bits on every CPU at any ``x``.

    >>> bool(abs(float(sin(np.pi / 6)) - 0.5) < 1.2e-16)
    True
    """
    s, c, q = _reduce(np.asarray(x, dtype=np.float64))
    return np.choose(q, (s, c, -s, -c))


def cos(x: ArrayLike) -> NDArray[np.float64]:
    """``cos x``, as :func:`sin`."""
    s, c, q = _reduce(np.asarray(x, dtype=np.float64))
    return np.choose(q, (c, -s, -c, s))


def log(x: ArrayLike) -> NDArray[np.float64]:
    """Natural logarithm of positive finite ``x``, to about 1 ulp.

    ``x = m 2^e`` with ``m`` in ``[1/√2, √2)``, ``log m = 2 atanh(s)``, ``s = (m - 1)/(m + 1)``
    by its series to ``s^23`` (``|s| <= 0.172``: truncation below 1e-19), plus ``e ln2``.

    >>> bool(abs(float(log(np.e)) - 1.0) <= 2.3e-16), float(log(1.0))
    (True, 0.0)
    """
    x = np.asarray(x, dtype=np.float64)
    if np.any(~(x > 0.0)) or not np.all(np.isfinite(x)):
        raise ValueError("log: every argument must be positive and finite")
    m, e = np.frexp(x)  # x = m 2^e, m in [0.5, 1)
    low = m < 0.7071067811865476
    m = np.where(low, 2.0 * m, m)
    e = np.where(low, e - 1, e).astype(np.float64)
    s = (m - 1.0) / (m + 1.0)
    s2 = s * s
    p = np.full_like(s, 1.0 / 23.0)
    for n in range(21, 0, -2):
        p = p * s2 + 1.0 / n
    return (e * _LN2_HI + (2.0 * s * p + e * _LN2_LO))


def matmul(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """``a @ b`` over leading axes, each entry summed over ``k = 0, 1, ...`` in that order.

    >>> matmul([[1.0, 2.0]], [[3.0], [4.0]]).tolist()
    [[11.0]]
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape[-1] != b.shape[-2]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not align")
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for k in range(1, a.shape[-1]):
        out = out + a[..., :, k, None] * b[..., None, k, :]
    return out


def dot(x: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """``x @ v`` for ``x`` (..., k) and a vector ``v`` (k,), summed over ``k`` in order.

    >>> float(dot([1.0, 2.0], [3.0, 4.0]))
    11.0
    """
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if v.shape != x.shape[-1:]:
        raise ValueError(f"dot: shapes {x.shape} and {v.shape} do not align")
    out = x[..., 0] * v[0]
    for k in range(1, v.shape[0]):
        out = out + x[..., k] * v[k]
    return out


def solve(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """``a^{-1} b`` for one square ``a`` (n, n) and ``b`` (n,) or (n, m): Gaussian elimination
    with partial pivoting.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``a`` is singular (a zero pivot).
    """
    a = np.array(a, dtype=np.float64)
    b = np.array(b, dtype=np.float64)
    vector = b.ndim == 1
    if vector:
        b = b[:, None]
    n = a.shape[0]
    if a.shape != (n, n) or b.shape[0] != n:
        raise ValueError(f"solve: a must be square and match b, got {a.shape} and {b.shape}")
    for k in range(n):
        pivot = k + int(np.argmax(np.abs(a[k:, k])))  # the first of equal magnitudes
        if a[pivot, k] == 0.0:
            raise np.linalg.LinAlgError("solve: singular matrix")
        if pivot != k:
            a[[k, pivot]] = a[[pivot, k]]
            b[[k, pivot]] = b[[pivot, k]]
        factors = a[k + 1:, k] / a[k, k]
        a[k + 1:, k:] = a[k + 1:, k:] - factors[:, None] * a[k, k:]
        b[k + 1:] = b[k + 1:] - factors[:, None] * b[k]
    x = np.empty_like(b)
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, n):
            acc = acc - a[k, j] * x[j]
        x[k] = acc / a[k, k]
    return x[:, 0] if vector else x


def inv(a: ArrayLike) -> NDArray[np.float64]:
    """``a^{-1}`` for one square matrix (:func:`solve` on the identity)."""
    a = np.asarray(a, dtype=np.float64)
    return solve(a, np.eye(a.shape[0]))


def eigh3(S: ArrayLike, sweeps: int = 8) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eigenvalues and orthonormal eigenvectors of symmetric 3 x 3 matrices (..., 3, 3).

    Cyclic Jacobi rotations (Golub and Van Loan, Algorithm 8.5.3), a fixed number of sweeps
    for every matrix, so a matrix gives the same bits alone as in a batch; only the lower
    triangle is read. Eight sweeps converge far below round-off for any symmetric 3 x 3 (the
    convergence is quadratic after the first sweep; the tests check the residual).

    Returns
    -------
    lam : ndarray, shape (..., 3)
        In no particular order.
    Q : ndarray, shape (..., 3, 3)
        ``S Q[:, i] = lam[i] Q[:, i]``.
    """
    S = np.asarray(S, dtype=np.float64)
    A = np.empty_like(S)
    for i in range(3):
        for j in range(3):
            A[..., i, j] = S[..., max(i, j), min(i, j)]
    Q = np.zeros_like(S)
    for i in range(3):
        Q[..., i, i] = 1.0
    for _ in range(sweeps):
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[..., p, q]
            rotate = apq != 0.0
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                tau = (A[..., q, q] - A[..., p, p]) / (2.0 * apq)
                t = np.where(tau >= 0.0, 1.0, -1.0) / (np.abs(tau) + np.sqrt(1.0 + tau * tau))
            t = np.where(rotate & np.isfinite(tau), t, 0.0)
            c = 1.0 / np.sqrt(1.0 + t * t)
            s = t * c
            # A <- J^T A J with J the rotation in the (p, q) plane: columns, then rows.
            ap, aq = A[..., :, p].copy(), A[..., :, q].copy()
            A[..., :, p] = c[..., None] * ap - s[..., None] * aq
            A[..., :, q] = s[..., None] * ap + c[..., None] * aq
            ap, aq = A[..., p, :].copy(), A[..., q, :].copy()
            A[..., p, :] = c[..., None] * ap - s[..., None] * aq
            A[..., q, :] = s[..., None] * ap + c[..., None] * aq
            A[..., p, q] = np.where(rotate, 0.0, A[..., p, q])
            A[..., q, p] = A[..., p, q]
            qp, qq = Q[..., :, p].copy(), Q[..., :, q].copy()
            Q[..., :, p] = c[..., None] * qp - s[..., None] * qq
            Q[..., :, q] = s[..., None] * qp + c[..., None] * qq
    return np.stack([A[..., i, i] for i in range(3)], axis=-1), Q


def _norm1(a: NDArray[np.float64]) -> float:
    """The largest absolute column sum, summed in row order."""
    total = np.abs(a[0])
    for row in a[1:]:
        total = total + np.abs(row)
    return float(total.max())


def expm(a: ArrayLike) -> NDArray[np.float64]:
    """Matrix exponential of one square matrix: scaling and squaring with a degree-18 Taylor
    polynomial on ``a / 2^s``, ``s`` such that the scaled 1-norm is at most 1/2 (truncation
    below ``0.5^19 / 19! ≈ 2e-23`` relative)."""
    a = np.asarray(a, dtype=np.float64)
    n = a.shape[0]
    _, e = np.frexp(_norm1(a))  # the norm is m 2^e, m in [0.5, 1): m 2^e / 2^(e+1) < 1/2
    s = max(0, int(e) + 1)
    scaled = a / np.ldexp(1.0, s)
    eye = np.eye(n)
    result = eye
    for k in range(18, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ... (I + X/18)))
        result = eye + matmul(scaled, result) / k
    for _ in range(s):
        result = matmul(result, result)
    return result


def dare(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, *, max_iter: int = 100,
         rtol: float = 1e-15) -> NDArray[np.float64]:
    r"""Stabilising solution ``P`` of the discrete algebraic Riccati equation

    .. math:: P = A^\top P A - A^\top P B (R + B^\top P B)^{-1} B^\top P A + Q,

    by the structure-preserving doubling algorithm (Chu, Fan and Lin 2005): with
    ``G_0 = B R^{-1} B^T``, ``H_0 = Q``, ``A_0 = A``,
    ``A_{k+1} = A_k (I + G_k H_k)^{-1} A_k``,
    ``G_{k+1} = G_k + A_k (I + G_k H_k)^{-1} G_k A_k^T``,
    ``H_{k+1} = H_k + A_k^T H_k (I + G_k H_k)^{-1} A_k``, and ``H_k -> P`` quadratically. It
    stops once an iteration changes ``H`` by less than ``rtol`` of its norm.

    Raises
    ------
    ValueError
        If it does not converge in ``max_iter`` iterations (no stabilising solution).
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    H = np.asarray(Q, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    G = matmul(B, solve(R, B.T))
    G = 0.5 * (G + G.T)
    H = 0.5 * (H + H.T)
    eye = np.eye(A.shape[0])
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging iteration is refused below
        return _doubling(A, G, H, eye, max_iter, rtol)


def _doubling(A: NDArray[np.float64], G: NDArray[np.float64], H: NDArray[np.float64],
              eye: NDArray[np.float64], max_iter: int, rtol: float) -> NDArray[np.float64]:
    """The iteration of :func:`dare`."""
    for _ in range(max_iter):
        W = eye + matmul(G, H)
        WA = solve(W, A)
        WG = solve(W, G)
        G_next = G + matmul(A, matmul(WG, A.T))
        H_next = H + matmul(A.T, matmul(H, WA))
        A = matmul(A, WA)
        G = 0.5 * (G_next + G_next.T)
        H_new = 0.5 * (H_next + H_next.T)
        if not np.all(np.isfinite(H_new)):
            break
        done = _norm1(H_new - H) <= rtol * _norm1(H_new)
        H = H_new
        if done:
            return H
    raise ValueError("dare: the doubling iteration did not converge (no stabilising solution)")
