"""mt_gym.portable: accurate against numpy, scipy and LAPACK, and the same bits wherever it runs.

The bits themselves are checked across dispatch levels in ``tests/test_dispatch_levels.py``;
here each function is checked for what it computes, and the exact step built on it for being
one computation: the numpy step and the compiled kernel, one plant alone and among many.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.special

from mt_gym import portable
from mt_gym.plant import MusculotendonParams, PlantParams, compiled
from mt_gym.plant.stacked import StackedExactStep
from mt_gym.plant.zoh import ExactStep, StepConstants

EPS = np.finfo(np.float64).eps
RNG = np.random.default_rng(20261221)


def _ulps(got, want):
    got, want = np.asarray(got), np.asarray(want)
    return np.max(np.abs(got - want) / np.maximum(np.abs(want), np.finfo(float).tiny)) / EPS


@pytest.mark.parametrize(("ours", "theirs", "low", "high", "max_ulps"), [
    (portable.exp, np.exp, -700.0, 700.0, 1.0),
    (portable.expm1, np.expm1, -2.0, 2.0, 3.0),
    (portable.exprel, scipy.special.exprel, -30.0, 30.0, 3.0),
    (portable.tanh, np.tanh, -20.0, 20.0, 3.0),
    (portable.sin, np.sin, -300.0, 300.0, 1.0),
    (portable.cos, np.cos, -300.0, 300.0, 1.0),
])
def test_elementary_functions_are_within_a_few_ulps_of_numpy(ours, theirs, low, high, max_ulps):
    x = RNG.uniform(low, high, 200_000)
    if ours in (portable.sin, portable.cos):  # relative error is meaningless next to a zero
        x = x[np.abs(theirs(x)) > 1e-3]
    assert _ulps(ours(x), theirs(x)) <= max_ulps


def test_log_is_within_two_ulps_and_inverts_exp():
    x = np.exp(RNG.uniform(-700, 700, 200_000))
    assert _ulps(portable.log(x), np.log(x)) <= 2.0
    with pytest.raises(ValueError, match="positive"):
        portable.log([1.0, 0.0])


def test_small_arguments_keep_their_relative_accuracy():
    x = np.logspace(-300, -1, 500)
    for sign in (1.0, -1.0):
        assert _ulps(portable.expm1(sign * x), np.expm1(sign * x)) <= 3.0
        assert _ulps(portable.tanh(sign * x), np.tanh(sign * x)) <= 3.0
        assert _ulps(portable.sin(sign * x), np.sin(sign * x)) <= 1.0
    assert portable.exprel(0.0) == 1.0 and portable.tanh(0.0) == 0.0


def test_matmul_dot_solve_and_inv_match_numpy():
    a = RNG.normal(size=(7, 5, 6))
    b = RNG.normal(size=(7, 6, 3))
    np.testing.assert_allclose(portable.matmul(a, b), a @ b, rtol=1e-13, atol=1e-14)
    v = RNG.normal(size=6)
    np.testing.assert_allclose(portable.dot(a, v), a @ v, rtol=1e-13, atol=1e-14)
    m = RNG.normal(size=(6, 6)) + 6 * np.eye(6)
    rhs = RNG.normal(size=(6, 2))
    np.testing.assert_allclose(portable.solve(m, rhs), np.linalg.solve(m, rhs), rtol=1e-12)
    np.testing.assert_allclose(portable.inv(m) @ m, np.eye(6), atol=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        portable.solve(np.ones((3, 3)) * [[1], [1], [0]], np.ones(3))
    with pytest.raises(ValueError, match="align"):
        portable.matmul(a, a)


def test_eigh3_gives_orthonormal_eigenvectors_of_symmetric_matrices():
    m = RNG.normal(size=(500, 3, 3)) * np.array([1.0, 30.0, 1e3])
    S = m + np.swapaxes(m, -1, -2)
    lam, Q = portable.eigh3(S)
    scale = np.abs(np.linalg.eigvalsh(S)).max(-1)
    residual = S @ Q - Q * lam[:, None, :]
    assert np.abs(residual).max(axis=(-2, -1)).max() <= 20 * EPS * scale.max()
    np.testing.assert_allclose(np.swapaxes(Q, -1, -2) @ Q, np.broadcast_to(np.eye(3), Q.shape),
                               atol=1e-15 * 8)
    np.testing.assert_allclose(np.sort(lam, -1), np.linalg.eigvalsh(S),
                               atol=20 * EPS * scale.max())
    # one matrix alone gives the bits it gives in the batch
    lam0, Q0 = portable.eigh3(S[17])
    assert np.array_equal(lam0, lam[17]) and np.array_equal(Q0, Q[17])


def test_expm_matches_scipy():
    from mt_gym.controllers.lqr import difference_model

    for scale in (1e-3, 1.0, 3.0):
        a = RNG.normal(size=(5, 5)) * scale
        np.testing.assert_allclose(portable.expm(a), scipy.linalg.expm(a), rtol=1e-12,
                                   atol=1e-14 * np.abs(scipy.linalg.expm(a)).max())
    for dt in (0.001, 0.01, 0.1):  # the LQR's discretisation, tendon poles near -1342 1/s
        Ad, Bd = difference_model(PlantParams(), dt)
        aug = scipy.linalg.logm(np.block([[Ad, Bd], [np.zeros((1, 4)), np.ones((1, 1))]])).real
        ref = scipy.linalg.expm(aug)
        np.testing.assert_allclose(portable.expm(aug), ref, rtol=1e-12, atol=1e-15 * np.abs(ref).max())


def test_dare_solves_the_riccati_equation_as_scipy_does():
    from mt_gym.controllers.lqr import LQRWeights, difference_model

    Ad, Bd = difference_model(PlantParams(), 0.01)
    Q, R = LQRWeights().matrices(PlantParams())
    P = portable.dare(Ad, Bd, Q, R)
    reference = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    np.testing.assert_allclose(P, reference, rtol=1e-9)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    residual = Ad.T @ P @ Ad - Ad.T @ P @ Bd @ K + Q - P
    assert np.abs(residual).max() <= 1e-10 * np.abs(P).max()
    with pytest.raises(ValueError, match="converge"):
        portable.dare(np.diag([2.0, 0.5]), np.zeros((2, 1)), np.eye(2), np.eye(1))


def test_step_constants_of_a_plant_are_the_same_bits_alone_as_among_many():
    masses = RNG.uniform(0.5, 3.0, 64)
    params = [PlantParams(mass=float(m)) for m in masses]
    stacked = StackedExactStep([ExactStep(p, 0.01) for p in params])
    for k in (0, 31, 63):
        alone = StepConstants.of(params[k], 0.01)
        assert np.array_equal(stacked.kernel_constants()[k, 14:].reshape(4, 14), alone.affine_map)


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_numpy_step_is_the_compiled_step_bit_for_bit(dt):
    """Same operations in the same order, and portable.exp is the kernel's exponential."""
    if compiled.kernel() is None:
        pytest.skip("the compiled step is not built")
    n = 2000
    x = np.vstack([RNG.uniform(-0.1, 0.1, n), RNG.uniform(-1, 1, n), RNG.uniform(0, 300, (2, n)),
                   RNG.uniform(0, 1, (2, n))])
    u = RNG.uniform(0, 1, (2, n))
    one = ExactStep(PlantParams(), dt)
    assert np.array_equal(one.advance_columns(x, u), compiled.advance_columns(one, x, u))
    alone = np.array([one.advance_columns(x[:, i:i + 1], u[:, i:i + 1])[:, 0]
                      for i in range(50)]).T
    assert np.array_equal(alone, one.advance_columns(x[:, :50], u[:, :50]))
    many = StackedExactStep([ExactStep(PlantParams(mass=float(m)), dt)
                             for m in RNG.uniform(0.5, 3.0, n)])
    assert np.array_equal(many.advance_columns(x, u), compiled.advance_columns(many, x, u))


def test_close_rates_take_the_series_in_both_steps_alike():
    """A plant whose tendon mode meets an activation rate at some excitation (test_zoh's
    coincidence, checked there against Radau): the kernel's second pass (series for ψ, true
    divisions) and numpy's give the same bits, next to the meeting point and away from it."""
    if compiled.kernel() is None:
        pytest.skip("the compiled step is not built")
    muscle = MusculotendonParams(tendon_slack_length=30 * (0.2703 / 0.1) / 40.0)
    step = ExactStep(PlantParams(muscle1=muscle, muscle2=muscle), 0.01)
    meet = (40.0 - muscle.c1) / muscle.c2
    n = 301
    x = np.vstack([RNG.uniform(-0.05, 0.05, (2, n)), RNG.uniform(0, 100, (2, n)),
                   RNG.uniform(0, 1, (2, n))])
    u = np.clip(np.vstack([meet + np.linspace(-0.3, 0.3, n), RNG.uniform(0, 1, n)]), 0.0, 1.0)
    y = step.advance_columns(x, u)
    assert np.all(np.isfinite(y))
    assert np.array_equal(y, compiled.advance_columns(step, x, u))
    alone = np.array([compiled.advance_columns(step, x[:, i:i + 1], u[:, i:i + 1])[:, 0]
                      for i in range(0, n, 10)]).T
    assert np.array_equal(alone, y[:, ::10])
