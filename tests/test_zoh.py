import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mt_gym.plant import ExactStep, MusculotendonParams, PlantParams, exact_step

from .conftest import TYPICAL, eq14_reference, relative_deviation, stabilising_gain

P = PlantParams()


def step(x, u, dt, params):
    """States as rows (..., 6): ``ExactStep.__call__`` of the cached step."""
    return exact_step(params, float(dt))(x, u)


def _excitation(x, K, noise):
    """Stabilising signed feedback split onto the two muscles, plus random co-activation."""
    w = float(-(K @ x)[0])
    return np.clip(np.array([max(w, 0.0), max(-w, 0.0)]) + noise, 0.0, 1.0)


def _radau(x, u, dt):
    """Radau at rtol 1e-12 on eq. (14) as written out in conftest; with ``u`` fixed the field is
    affine, so it is evaluated as ``A x + b`` (read off the reference) to keep the test fast."""
    b = eq14_reference(np.zeros(6), u)
    A = np.column_stack([eq14_reference(e, u) - b for e in np.eye(6)])
    sol = solve_ivp(lambda t, y: A @ y + b, (0.0, dt), x, method="Radau", rtol=1e-12,
                    atol=1e-15 * TYPICAL, jac=A)
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_1000_steps_match_radau_within_1e_8_of_typical_magnitudes(dt):
    rng = np.random.default_rng(7)
    K = stabilising_gain(dt)
    noise = rng.uniform(0.0, 0.1, (1000, 2))
    stepper = exact_step(P, dt)
    ours = np.array([0.04, -0.02, 5.0, 3.0, 0.2, 0.1])
    ref, column = ours.copy(), ours.copy()
    worst = worst_column = 0.0
    for k in range(1000):
        # Each trajectory computes its own excitation, so the closed loop keeps both bounded
        # and round-off is not amplified by the open-loop instability.
        ours = stepper(ours, _excitation(ours, K, noise[k]))
        column = stepper.advance_columns(column[:, None],
                                         _excitation(column, K, noise[k])[:, None])[:, 0]
        ref = _radau(ref, _excitation(ref, K, noise[k]), dt)
        worst = max(worst, float(np.max(np.abs(ours - ref) / TYPICAL)))
        worst_column = max(worst_column, float(np.max(np.abs(column - ref) / TYPICAL)))
    assert np.all(np.abs(ref[:2]) < [0.1, 1.0]), "trajectory should stay bounded"
    print(f"dt={dt}: worst scaled deviation from Radau {worst:.2e} (arrays), "
          f"{worst_column:.2e} (one column)")  # shown with pytest -s
    assert worst <= 1e-8 and worst_column <= 1e-8


def test_activation_follows_its_closed_form_exponential(rng):
    m = P.muscle1
    for dt in (1e-4, 1e-2, 0.3):
        a0, u = rng.uniform(0, 1, 2), rng.uniform(0, 1, 2)
        x = np.concatenate([[0.01, 0.0, 1.0, 1.0], a0])
        rate = m.c1 + m.c2 * u
        a_inf = m.c3 * u / rate
        np.testing.assert_allclose(step(x, u, dt, P)[4:], a_inf + (a0 - a_inf) * np.exp(-rate * dt),
                                   rtol=1e-13, atol=1e-15)


def test_batched_step_equals_single_steps(rng):
    x = rng.uniform(-1, 1, (64, 6))
    x[:, 4:] = rng.uniform(0, 1, (64, 2))
    u = rng.uniform(0, 1, (64, 2))
    batched = step(x, u, 0.01, P)
    for i in (0, 17, 63):
        assert relative_deviation(batched[i], step(x[i], u[i], 0.01, P)) < 1e-13


def test_step_composes_for_constant_excitation(rng):
    x = np.array([0.03, 0.1, 20.0, 10.0, 0.3, 0.6])
    u = np.array([0.8, 0.1])
    two_halves = step(step(x, u, 0.005, P), u, 0.005, P)
    assert np.max(np.abs(step(x, u, 0.01, P) - two_halves) / TYPICAL) < 1e-11


def test_exact_when_a_mechanical_mode_meets_the_activation_rate():
    # For identical muscles F1 + F2 decays at exactly -b. With b = 40 1/s (a long tendon) and
    # u1 = (b - c1)/c2 the activation rate c1 + c2 u1 equals b: the closed form's divided
    # difference is 0/0 there and must take its limit.
    vm = 0.2703 / 0.1
    muscle = MusculotendonParams(tendon_slack_length=30 * vm / 40.0)
    p = PlantParams(muscle1=muscle, muscle2=muscle)
    assert muscle.force_decay_rate == pytest.approx(40.0)
    u = np.array([(40.0 - muscle.c1) / muscle.c2, 0.0])
    assert muscle.c1 + muscle.c2 * u[0] == pytest.approx(40.0, rel=1e-15)
    x = np.array([0.02, 0.0, 0.0, 0.0, 0.5, 0.2])

    def field(t, y):
        m = muscle
        return np.array([
            -y[1], (y[2] - y[3] - y[1]) / 3.8,
            m.stiffness * y[1] + m.force_rate_per_activation * y[4] - m.force_decay_rate * y[2],
            -m.stiffness * y[1] + m.force_rate_per_activation * y[5] - m.force_decay_rate * y[3],
            (m.c3 - m.c2 * y[4]) * u[0] - m.c1 * y[4], (m.c3 - m.c2 * y[5]) * u[1] - m.c1 * y[5],
        ])

    sol = solve_ivp(field, (0, 0.01), x, method="Radau", rtol=1e-12, atol=1e-15 * TYPICAL)
    stepper = ExactStep(p, 0.01)
    assert stepper._close_pairs, "the coincidence must be detected"
    assert np.max(np.abs(stepper(x, u) - sol.y[:, -1]) / TYPICAL) < 1e-8
    column = stepper.advance_columns(x[:, None], u[:, None])[:, 0]
    assert np.max(np.abs(column - sol.y[:, -1]) / TYPICAL) < 1e-8


def test_long_steps_stay_finite_up_to_the_stated_limit_and_are_refused_past_it():
    # The limit is where the unstable mode grows by 1e8 in one period: ln(1e8) / λ_max.
    limit = np.log(1e8) / ExactStep(P, 0.01).eigenvalues.max()
    assert 0.95 < limit < 0.96  # the 0.9575 s stated in the docstring, for the paper's values
    x = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    for dt in (0.5, 0.999 * limit):
        assert np.all(np.isfinite(step(x, [0.3, 0.0], dt, P)))
    for dt in (1.001 * limit, 5.0, 1e3):
        with pytest.raises(ValueError, match="dt <= 0.9575 s"):
            ExactStep(P, dt)


def test_rejects_bad_step_length():
    for bad in (0.0, -0.01, np.nan, np.inf):
        with pytest.raises(ValueError, match="dt"):
            ExactStep(P, bad)


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-0.13, 0.13), st.floats(-3, 3), st.floats(-300, 300),
                 st.floats(-300, 300), st.floats(0, 1), st.floats(0, 1)),
       st.floats(0, 1), st.floats(0, 1), st.sampled_from([1e-4, 1e-3, 1e-2, 0.1]))
def test_a_column_alone_gives_the_bits_it_has_in_a_batch(x, u1, u2, dt):
    # the single env is the vector env's one-column case: a column's bits may not depend on
    # the columns beside it
    stepper = exact_step(P, dt)
    rng = np.random.default_rng(0)
    others = np.vstack((rng.uniform(-0.1, 0.1, (4, 7)), rng.uniform(0, 1, (2, 7))))
    batch = np.column_stack((others[:, :3], x, others[:, 3:]))
    u = np.column_stack((rng.uniform(0, 1, (2, 3)), [u1, u2], rng.uniform(0, 1, (2, 4))))
    alone = stepper.advance_columns(np.array(x)[:, None], np.array([[u1], [u2]]))
    np.testing.assert_array_equal(alone[:, 0], stepper.advance_columns(batch, u)[:, 3])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=40),
       st.sampled_from([1e-3, 1e-2, 5e-2]))
def test_activations_stay_in_unit_interval_for_any_excitation_sequence(us, dt):
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for u in us:
        x = step(x, np.array(u), dt, P)
        assert np.all(x[4:] >= 0.0) and np.all(x[4:] <= 1.0)


def test_force_response_adds_an_external_force_on_the_mass_exactly(rng):
    stepper = exact_step(P, 0.01)
    x = np.array([0.03, -0.05, 12.0, 7.0, 0.2, 0.4])
    u = np.array([0.6, 0.1])
    force = 2.5  # N, pushing x1 up, i.e. the error x̃1 = xd - x1 down

    def pushed(t, y):
        dy = eq14_reference(y, u)
        dy[1] += force / 3.8
        return dy

    sol = solve_ivp(pushed, (0, 0.01), x, method="Radau", rtol=1e-12, atol=1e-15 * TYPICAL)
    ours = stepper(x, u)
    ours[:4] += stepper.force_response * force
    assert relative_deviation(ours, sol.y[:, -1]) < 1e-10
    assert stepper.force_response[0] < 0 < stepper.force_response[1]
