import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mt_gym.controllers import SwitchedTanhPD
from mt_gym.plant import PlantParams, dynamics, jacobian, pd_linearization

from .conftest import eq14_reference

P = PlantParams()

states = st.tuples(
    st.floats(-0.13, 0.13), st.floats(-2, 2), st.floats(-200, 200), st.floats(-200, 200),
    st.floats(0, 1), st.floats(0, 1),
).map(np.array)
excitations = arrays(np.float64, 2, elements=st.floats(0, 1))


@settings(max_examples=200, deadline=None)
@given(states, excitations)
def test_dynamics_equals_eq14_written_out(x, u):
    np.testing.assert_allclose(dynamics(x, u, P), eq14_reference(x, u), rtol=1e-12, atol=1e-9)


def test_dynamics_is_batched(rng):
    x = rng.uniform(-1, 1, (3, 5, 6))
    u = rng.uniform(0, 1, (3, 5, 2))
    batched = dynamics(x, u, P)
    assert batched.shape == (3, 5, 6)
    np.testing.assert_allclose(batched[2, 4], dynamics(x[2, 4], u[2, 4], P))
    assert dynamics(x, np.array([0.5, 0.1]), P).shape == (3, 5, 6)  # broadcast excitations


def test_open_loop_is_unstable_as_plant_notes_say():
    Jx, _ = jacobian(np.zeros(6), np.zeros(2), P)
    eig = np.sort(np.linalg.eigvals(Jx).real)
    np.testing.assert_allclose(eig, [-1362.0, -1342.5, -20, -20, 0, 19.24], atol=0.06)
    # the negative damping 2k/b of the tendons exceeds Fv: the source of the instability
    m = P.muscle1
    negative_damping = 2 * m.stiffness / m.force_decay_rate
    assert negative_damping == pytest.approx(75.16, abs=0.01)
    assert negative_damping > P.viscosity


def _central_difference(f, x, eps):
    return np.column_stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(x.size)])


@settings(max_examples=50, deadline=None)
@given(states, excitations)
def test_jacobian_equals_central_differences(x, u):
    Jx, Ju = jacobian(x, u, P)
    np.testing.assert_allclose(Jx, _central_difference(lambda y: dynamics(y, u, P), x, 1e-6),
                               rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(Ju, _central_difference(lambda v: dynamics(x, v, P), u, 1e-6),
                               rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("gains", [dict(kp=0.002, kv=0.23), dict(kp=0.03, kv=0.4, mu1=2.0, mu2=0.5)])
def test_eq22_is_the_jacobian_of_each_closed_loop_subsystem(gains):
    pd = SwitchedTanhPD(**gains)
    A1, A2 = pd_linearization(P, **gains)

    def f1(x):  # subsystem 1 of eq. (18): u1 = tanh(mu1 PD), u2 = 0, as a smooth field
        return dynamics(x, [np.tanh(pd.mu1 * (pd.kp * x[0] - pd.kv * x[1])), 0.0], P)

    def f2(x):
        return dynamics(x, [0.0, -np.tanh(pd.mu2 * (pd.kp * x[0] - pd.kv * x[1]))], P)

    np.testing.assert_allclose(A1, _central_difference(f1, np.zeros(6), 1e-7), rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(A2, _central_difference(f2, np.zeros(6), 1e-7), rtol=1e-7, atol=1e-6)


def _best_spectral_abscissa(params):
    best = np.inf
    for kp in np.geomspace(1e-6, 1e4, 40):
        for kv in np.geomspace(1e-4, 1e4, 40):
            A1, A2 = pd_linearization(params, kp=kp, kv=kv)
            best = min(best, max(np.linalg.eigvals(A).real.max() for A in (A1, A2)))
    return best


def test_lengths_read_as_centimetres_no_pd_gains_stabilise_eq22():
    # units note of mt_gym/plant/params.py: with L0M, LsT literally in cm the tendons are 100x
    # stiffer and no PD gains make A1, A2 Hurwitz (best spectral abscissa near +590 1/s); in
    # metres they can. (Full-state feedback could stabilise the cm reading:
    # tests/test_analysis_exact.py.)
    from mt_gym.plant import MusculotendonParams

    cm = MusculotendonParams(optimal_fiber_length=0.2703e-2, tendon_slack_length=0.0604e-2)
    literal = PlantParams(muscle1=cm, muscle2=cm)
    assert cm.stiffness == pytest.approx(100 * P.muscle1.stiffness)
    assert _best_spectral_abscissa(literal) > 500.0
    assert _best_spectral_abscissa(P) < 0.0
