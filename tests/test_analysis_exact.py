"""The analysis statements made exact: the decay-rate maximum, the largest certified decay, what
P (26) says about the gains, the sampled loop past its limit, and the lengths read in cm. Each
is checked against an independent computation (brute-force grids, a hand-built certificate, an
SDP, the env, closed-form polynomials)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from mt_gym.analysis import (  # noqa: E402
    PDGains,
    centimetre_reading,
    closed_loop_matrices,
    decay_rate,
    design_gains,
    difference_form,
    lyapunov_violation,
    max_certified_decay,
    maximise_decay_rate,
    paper_lyapunov_matrix,
    paper_p_gains,
    reduced_model,
    sampled_response,
    sampled_spectral_radius,
    slow_poles,
    verify_lyapunov,
)
from mt_gym.analysis.centimetres import PLACED_POLES, centimetre_params, pd_polynomial  # noqa: E402
from mt_gym.analysis.stability import DIFFERENCE_SUM_MAP  # noqa: E402
from mt_gym.controllers import SwitchedTanhPD  # noqa: E402
from mt_gym.controllers.pd import PRESETS  # noqa: E402
from mt_gym.plant import PlantParams, exact_step  # noqa: E402

PARAMS = PlantParams()
DEFAULT = PDGains.of(SwitchedTanhPD())

warnings.filterwarnings("ignore", message="Solution may be inaccurate")


def _alpha(kp: float, kv: float) -> float:
    return decay_rate(closed_loop_matrices(PARAMS, PDGains(kp=kp, kv=kv)))


# -- 1. the decay rate has a maximum ---------------------------------------------------------


@pytest.fixture(scope="module")
def peak():
    return maximise_decay_rate(PARAMS)


def test_decay_rate_maximum_beats_a_brute_force_grid(peak):
    broad = max(_alpha(kp, kv) for kp in np.geomspace(1e-7, 1e-2, 21)
                for kv in np.linspace(0.2, 0.3, 101))
    fine = max(_alpha(kp, kv) for kp in np.geomspace(1e-6, 1e-4, 11)
               for kv in np.linspace(0.218, 0.222, 401))
    assert max(broad, fine) <= peak.decay_rate + 1e-7
    assert fine >= peak.decay_rate - 5e-4  # the grid is coarse, not the maximiser wrong
    assert 0.1601 < peak.decay_rate < 0.1603
    # Eigenvalue routines lose a third of the digits at the triple root: ε^(1/3) of the scale.
    assert peak.decay_rate == pytest.approx(_alpha(peak.gains.kp, peak.gains.kv), abs=1e-4)
    # design_gains found the same maximum on its own search.
    assert design_gains(PARAMS, n_kp=15).best_decay_rate == pytest.approx(peak.decay_rate,
                                                                         abs=2e-4)


def _difference_polynomial(kp: float, kv: float) -> np.ndarray:
    """Characteristic polynomial of the closed-loop difference block, computed exactly from its
    float entries (Faddeev-LeVerrier in rationals): ``np.poly`` goes through eigenvalues, which
    a triple root spoils."""
    from fractions import Fraction

    A, b = reduced_model(PARAMS)
    M = [[Fraction(float(v)) for v in row] for row in A + np.outer(b, [kp, -kv, 0.0, 0.0])]
    n = len(M)
    coeffs = [Fraction(1)]
    Mk = [[Fraction(0)] * n for _ in range(n)]  # M_0 = 0
    for k in range(1, n + 1):
        # M_k = A M_{k-1} + c_{n-k+1} I;  c_{n-k} = -tr(A M_k) / k
        Mk = [[sum(M[i][j] * Mk[j][m] for j in range(n)) + (coeffs[-1] if i == m else 0)
               for m in range(n)] for i in range(n)]
        AM = [[sum(M[i][j] * Mk[j][m] for j in range(n)) for m in range(n)] for i in range(n)]
        coeffs.append(-sum(AM[i][i] for i in range(n)) / k)
    return np.array([float(c) for c in coeffs])


def test_decay_rate_maximum_is_a_triple_root_and_lower_on_either_side(peak):
    from mt_gym.analysis.design import ridge_decay_rate, ridge_point

    alpha, kp, kv = peak.decay_rate, peak.gains.kp, peak.gains.kv
    assert alpha == pytest.approx(0.160248, abs=5e-7)
    assert kp == pytest.approx(2.3431e-6, rel=1e-4) and kv == pytest.approx(0.2190661, abs=1e-7)
    # The difference block's polynomial is (λ - f)(λ + α)³ with f = -a3 + 3α: the three slow
    # poles share one real part (and imaginary part 0). Its coefficients are accurate where its
    # roots are not, so the check compares coefficients.
    coeffs = _difference_polynomial(kp, kv)
    fast = -coeffs[1] + 3.0 * alpha
    assert np.allclose(coeffs, np.poly([fast, -alpha, -alpha, -alpha]), rtol=1e-9, atol=0.0)
    slow = slow_poles(PARAMS, peak.gains)
    assert np.ptp(slow.real) < 2e-4 and np.abs(slow.real + alpha).max() < 2e-4
    # Lower on either side along the ridge: above kp* the ridge (a real pole and a pair of one
    # real part) falls with the pair's imaginary part; below kp* it collapses.
    above = [ridge_point(PARAMS, w) for w in (0.01, 0.1, 1.0)]
    rates = [r for _, r in above]
    assert all(r < alpha for r in rates) and rates == sorted(rates, reverse=True)
    for g, r in above[1:]:
        assert g.kp > kp and _alpha(g.kp, g.kv) == pytest.approx(r, abs=1e-8)
    for factor in (0.97, 0.9, 0.5):
        _, below = ridge_decay_rate(PARAMS, factor * kp, (0.2, 0.25))
        assert below < alpha - 1e-4
    # The bound holds at any gains: no kv on a fine scan near the peak beats it.
    near = max(_alpha(k, v) for k in kp * np.array([0.8, 1.0, 1.25, 2.0])
               for v in kv + np.linspace(-2e-5, 2e-5, 81))
    assert near <= alpha + 1e-4


def test_hurwitz_for_every_kp_below_the_routh_limit():
    from mt_gym.analysis.design import hurwitz_kp_limit

    limit = hurwitz_kp_limit(PARAMS, DEFAULT.kv)
    assert 0.0085 < limit < 0.0086
    for kp in (1e-12, 1e-10, 1e-8, 1e-6, 2.84e-5, 1e-3, limit * (1 - 1e-6)):
        assert _alpha(kp, DEFAULT.kv) > 0.0, kp
    for kp in (limit * (1 + 1e-6), 0.02, 1.0):
        assert _alpha(kp, DEFAULT.kv) < 0.0, kp


def test_position_compliance_is_the_static_balance():
    from mt_gym.analysis.design import position_compliance

    m = PARAMS.muscle1
    for g in (DEFAULT, PDGains(kp=2.3431e-6, kv=0.219)):
        expected = m.c1 * m.force_decay_rate / (m.force_rate_per_activation * m.c3 * g.kp)
        assert position_compliance(PARAMS, g) == pytest.approx(expected, rel=1e-9)
    assert position_compliance(PARAMS, DEFAULT) * 1e-3 == pytest.approx(1.04e-3, rel=1e-2)


def test_decay_rate_falls_to_zero_as_kp_vanishes(peak):
    rates = dict(zip(peak.kp_probe[:-1], peak.ridge_rate[:-1], strict=True))
    assert rates[1e-6] < 0.08 and rates[1e-7] < 0.03 and rates[1e-8] < 0.01
    assert rates[1e-8] < rates[1e-7] < rates[1e-6] < peak.decay_rate
    # alpha^3 <= |product of the slow poles|, and the product is proportional to kp.
    assert np.all(peak.ridge_rate[:-1] ** 3 <= peak.slow_pole_product[:-1])
    ratios = peak.slow_pole_product[1:-1] / peak.slow_pole_product[:-2]
    assert np.allclose(ratios, 10.0, rtol=1e-6)
    # Independent of the ridge search: a fine kv scan at kp = 1e-7 never exceeds it.
    scan = max(_alpha(1e-7, kv) for kv in np.linspace(0.215, 0.225, 2001))
    assert scan <= rates[1e-7] + 1e-6


def test_slow_poles_sum_nearly_the_same_whatever_the_gains(peak):
    traces = []
    sums = []
    for kp in np.geomspace(1e-7, 1e-2, 8):
        for kv in np.linspace(0.2, 0.3, 5):
            g = PDGains(kp=kp, kv=kv)
            traces.append(np.trace(closed_loop_matrices(PARAMS, g)[0]))
            sums.append(slow_poles(PARAMS, g).real.sum())
            # The bound that makes the maximum a maximum.
            assert _alpha(kp, kv) <= -sums[-1] / 3 + 1e-9
    assert np.ptp(traces) == pytest.approx(0.0, abs=1e-9)
    assert -0.51 < min(sums) and max(sums) < -0.37
    assert peak.decay_rate == pytest.approx(-peak.slow_pole_sum / 3, abs=1e-5)


# -- 2. the common Lyapunov function certifies up to the decay rate --------------------------


def test_difference_form_is_one_lti_system_with_a_stable_add_on():
    for g in (DEFAULT, PDGains(kp=1e-3, kv=0.3), PDGains(kp=0.02, kv=0.25)):
        Z1, Z2 = (difference_form(A) for A in closed_loop_matrices(PARAMS, g))
        assert np.allclose(Z1[:4, :4], Z2[:4, :4], rtol=0, atol=1e-9)
        assert np.allclose(Z1[:4, 4:], 0.0, atol=1e-9) and np.allclose(Z2[:4, 4:], 0.0, atol=1e-9)
        assert np.allclose(Z1[4:, 4:], Z2[4:, 4:], atol=1e-9)
        assert np.allclose(np.sort(np.linalg.eigvals(Z1[4:, 4:]).real),
                           [-PARAMS.muscle1.force_decay_rate, -PARAMS.muscle1.c1])


def test_largest_certified_decay_reaches_the_decay_rate():
    As = closed_loop_matrices(PARAMS, DEFAULT)
    alpha = decay_rate(As)
    cert = max_certified_decay(As)
    assert cert.verified
    assert 0.995 * alpha < cert.certified_decay_rate <= alpha * (1 + 1e-9)
    # Re-check with plain eigenvalues: the generalised eigenvalues of (Q_i, P) are <= -2 gamma.
    from scipy.linalg import eigh

    for A in As:
        Q = A.T @ cert.P + cert.P @ A
        D = cert.scale
        top = eigh(D[:, None] * Q * D[None, :], D[:, None] * cert.P * D[None, :],
                   eigvals_only=True)[-1]
        assert top <= -2 * cert.certified_decay_rate * (1 - 1e-6)


def test_hand_built_cascade_certificate_for_gamma_just_below_the_rate():
    """The explanation in the report, built by hand: V = zᵀPz z + ε σᵀPσ σ."""
    from scipy.linalg import solve_continuous_lyapunov

    As = closed_loop_matrices(PARAMS, DEFAULT)
    alpha = decay_rate(As)
    gamma = 0.999 * alpha
    Z = difference_form(As[0])
    Az, As_ = Z[:4, :4], Z[4:, 4:]
    Pz = solve_continuous_lyapunov((Az + gamma * np.eye(4)).T, -np.eye(4))
    Ps = solve_continuous_lyapunov((As_ + gamma * np.eye(2)).T, -np.eye(2))
    T = DIFFERENCE_SUM_MAP
    # The cross terms cost a little decay for any ε > 0 and P is singular as ε → 0, so the
    # hand-built V certifies just below γ for some ε in between.
    for eps in 10.0 ** -np.arange(0, 12, 0.5):
        P = T.T @ np.block([[Pz, np.zeros((4, 2))], [np.zeros((2, 4)), eps * Ps]]) @ T
        cert = verify_lyapunov(P, As)
        if cert.verified and cert.certified_decay_rate >= 0.998 * alpha:
            break
    else:
        pytest.fail("no epsilon gave a certificate")


# -- 3. what P (26) says about the gains -----------------------------------------------------


@pytest.fixture(scope="module")
def p26():
    return paper_p_gains(PARAMS)


def test_mirror_reading_of_P26_is_positive_definite_and_the_other_is_not(p26):
    assert np.all(np.linalg.eigvalsh(paper_lyapunov_matrix(-1.0)) > 0)
    assert np.linalg.eigvalsh(paper_lyapunov_matrix(+1.0)).min() < 0
    P = paper_lyapunov_matrix()
    assert P[2, 5] == P[3, 4] == pytest.approx(-0.24376e-3 / 2) and P[4, 4] == P[5, 5]
    assert np.all(p26.p_eigenvalues > 0)


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")
def test_P26_least_violation_agrees_with_an_sdp(p26):
    """min t s.t. A_i(kp, kv)ᵀP + P A_i(kp, kv) ≼ t I: the same convex problem, by cvxpy."""
    import cvxpy as cp

    P = paper_lyapunov_matrix()
    base = closed_loop_matrices(PARAMS, PDGains(kp=1.0, kv=1.0))
    dkp = [a - b for a, b in zip(closed_loop_matrices(PARAMS, PDGains(kp=2.0, kv=1.0)), base,
                                 strict=True)]
    dkv = [a - b for a, b in zip(closed_loop_matrices(PARAMS, PDGains(kp=1.0, kv=2.0)), base,
                                 strict=True)]
    kp, kv, t = cp.Variable(), cp.Variable(), cp.Variable()
    cons = []
    for A0, Ap, Av in zip(base, dkp, dkv, strict=True):
        A00 = A0 - Ap - Av  # A at kp = kv = 0
        Q = lambda A: A.T @ P + P @ A  # noqa: E731
        M = Q(A00) + kp * 1e-3 * Q(Ap) + kv * Q(Av)
        cons.append(0.5 * (M + M.T) << t * np.eye(6))
    cp.Problem(cp.Minimize(t), cons).solve(solver=cp.CLARABEL)
    assert t.value == pytest.approx(p26.least_violation, rel=1e-3)
    assert float(kv.value) == pytest.approx(p26.gains.kv, abs=3e-4)
    assert p26.kp_band[0] <= float(kp.value) * 1e-3 <= p26.kp_band[1]


def test_P26_band_is_narrow_in_kv_and_no_gain_satisfies_the_condition(p26):
    assert p26.least_violation > 0
    assert p26.violation == pytest.approx(p26.least_violation, rel=1e-6)
    assert p26.kv_band[1] - p26.kv_band[0] < 1e-3
    assert p26.kv_band[0] < p26.gains.kv < p26.kv_band[1]
    assert 0.5e-3 < p26.kp_band[0] < p26.gains.kp < p26.kp_band[1] < 5e-3
    # Brute force: no grid point does better than the minimum.
    P = p26.P
    grid = [lyapunov_violation(PARAMS, PDGains(kp=kp, kv=kv), P)
            for kp in np.geomspace(1e-4, 1e-2, 15) for kv in np.linspace(0.225, 0.235, 41)]
    assert min(grid) >= p26.least_violation * (1 - 1e-9)
    # At the band's edges the violation is twice the least, inside it less.
    for kp in p26.kp_band:
        assert lyapunov_violation(PARAMS, PDGains(kp=kp, kv=p26.gains.kv), P) == pytest.approx(
            2 * p26.least_violation, rel=0.05)
    # The default design is far from what P certifies.
    assert lyapunov_violation(PARAMS, DEFAULT, P) > 100 * p26.least_violation


def test_p26_preset_is_the_centre_of_the_band_rounded(p26):
    kp, kv = PRESETS["p26"]
    assert kp == float(f"{p26.gains.kp:.3e}") and kv == float(f"{p26.gains.kv:.3e}")
    pd = SwitchedTanhPD.from_preset("p26")
    assert (pd.kp, pd.kv, pd.mu1, pd.mu2) == (kp, kv, 1.0, 1.0)
    As = closed_loop_matrices(PARAMS, pd)
    assert decay_rate(As) > 0.1
    assert sampled_spectral_radius(PARAMS, pd, pd.control_dt) < 1.0
    assert lyapunov_violation(PARAMS, pd, p26.P) < 1.01 * p26.least_violation


def test_design_preset_is_the_default():
    assert PRESETS["design"] == (SwitchedTanhPD().kp, SwitchedTanhPD().kv)
    with pytest.raises(ValueError, match="unknown SwitchedTanhPD preset 'x'"):
        SwitchedTanhPD.from_preset("x")


# -- 4. past the sampling limit ----------------------------------------------------------------


def test_sampled_response_matches_a_plain_step_loop():
    g = DEFAULT
    r = sampled_response(PARAMS, g, 2e-3, (0.05,), t_final=2.0, tail=2.0)
    step = exact_step(PARAMS, 2e-3)
    x = np.array([0.05, 0, 0, 0, 0, 0.0])
    peak_error = 0.0
    for _ in range(1000):
        x = step(x, SwitchedTanhPD().excitation(x))
        peak_error = max(peak_error, abs(x[0]))
    assert r.tail_amplitude[0] == pytest.approx(peak_error, rel=1e-9)


def test_sampled_exit_time_at_10ms_matches_the_env():
    import gymnasium as gym

    import mt_gym  # noqa: F401
    from mt_gym.controllers.pd import CoarseControlPeriodWarning
    from mt_gym.evaluation import rollout

    r = sampled_response(PARAMS, DEFAULT, 0.01, (0.05,), t_final=20.0, tail=1.0)
    env = gym.make("AgonistAntagonist-v0", control_dt=0.01, horizon=20.0, max_episode_steps=2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseControlPeriodWarning)
        traj = rollout(env, SwitchedTanhPD(), options={"state": np.array([0.05, 0, 0, 0, 0, 0.0])})
    assert traj.terminated and abs(traj.states[-1, 0]) > PARAMS.error_bound
    assert r.exit_time[0] == pytest.approx(traj.times[-1], abs=1e-9)
    assert 3.0 < r.exit_time[0] < 5.0


def test_just_above_the_limit_the_linearisation_diverges_but_the_loop_stays_bounded():
    assert sampled_spectral_radius(PARAMS, DEFAULT, 2e-3) > 1.0
    r = sampled_response(PARAMS, DEFAULT, 2e-3, (1e-3, 0.05), t_final=30.0, tail=3.0)
    assert np.all(np.isinf(r.exit_time))
    assert np.all(r.tail_amplitude < 0.05)


def test_well_above_the_limit_but_below_5ms_the_loop_leaves_the_range_as_the_env_does():
    """3 ms: a bounded oscillation no longer; the env terminates at the same step."""
    import gymnasium as gym

    import mt_gym  # noqa: F401
    from mt_gym.controllers.pd import CoarseControlPeriodWarning
    from mt_gym.evaluation import rollout

    r = sampled_response(PARAMS, DEFAULT, 3e-3, (0.05,), t_final=60.0, tail=1.0)
    env = gym.make("AgonistAntagonist-v0", control_dt=3e-3, horizon=60.0,
                   max_episode_steps=20000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseControlPeriodWarning)
        traj = rollout(env, SwitchedTanhPD(), options={"state": np.array([0.05, 0, 0, 0, 0, 0.0])})
    assert traj.terminated
    assert r.exit_time[0] == pytest.approx(traj.times[-1], abs=1e-9)
    assert 20.0 < r.exit_time[0] < 60.0


@pytest.mark.slow
def test_bounded_oscillation_at_2ms_is_the_same_from_1mm_and_5cm():
    r = sampled_response(PARAMS, DEFAULT, 2e-3, (1e-3, 0.05), t_final=300.0, tail=30.0)
    assert np.all(np.isinf(r.exit_time))
    assert r.tail_amplitude[0] == pytest.approx(r.tail_amplitude[1], rel=1e-3)
    assert 5e-3 < r.tail_amplitude[0] < 8e-3


# -- 5. the lengths read in centimetres ------------------------------------------------------


def test_cm_reading_no_pd_gain_stabilises_but_state_feedback_does():
    cm = centimetre_reading(PARAMS)
    assert cm.negative_gain_free < -1e6 and cm.metre_coefficient > 0
    assert cm.controllability_rank == 4
    assert np.allclose(np.sort(cm.placed_poles.real), sorted(PLACED_POLES), rtol=1e-5)
    literal = centimetre_params(PARAMS)
    # Independently, the 6-state polynomial of eq. (22) is the 4-state one times the sums'
    # gain-free factor (λ + c1)(λ + b), and for any gains (of either sign) some pole is unstable.
    m = literal.muscle1
    sums = np.poly([-m.c1, -m.force_decay_rate])
    p0, pkp, pkv = pd_polynomial(literal)
    rng = np.random.default_rng(0)
    for kp, kv in rng.uniform(-10, 10, (20, 2)) * 10.0 ** rng.uniform(-4, 3, (20, 1)):
        A1 = closed_loop_matrices(literal, PDGains(kp=1.0, kv=1.0))[0]
        A1[4, :2] = m.c3 * np.array([kp, -kv])  # any sign, which PDGains refuses
        full = np.poly(A1)
        reduced = p0 + kp * pkp + kv * pkv
        assert np.allclose(full, np.polymul(reduced, sums), rtol=1e-6, atol=1e-3 * np.abs(full))
        assert np.linalg.eigvals(A1).real.max() > 0
    # Controllable by structure: the chain d -> s -> x2 -> x̃1 with nonzero links, w -> d.
    A, b = reduced_model(literal)
    assert b[3] != 0 and A[2, 3] != 0 and A[1, 2] != 0 and A[0, 1] != 0
    assert np.all(b[:3] == 0) and A[0, 2] == A[0, 3] == A[1, 3] == 0
