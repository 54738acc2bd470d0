"""Switched LQR: its model against the exact step, stability of the sampled 6-state loop in both
switching regions, behaviour in the env, and the weight search that picked its defaults."""

import importlib.util
import json
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy.linalg import expm

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import LQRWeights, SwitchedLQR
from mt_gym.controllers.lqr import (
    DIFFERENCE_MAP,
    ControlPeriodMismatchWarning,
    difference_model,
)
from mt_gym.cost import BenchmarkCost
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams, exact_step

from .conftest import eq14_reference

ROOT = Path(__file__).resolve().parents[1]
P = PlantParams()
DT = 0.01


def _jacobian_of_eq14() -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the test-side eq. (14) at the origin (independent of mt_gym)."""
    eps = 1e-6
    Jx = np.column_stack([(eq14_reference(eps * e, np.zeros(2)) - eq14_reference(-eps * e,
                          np.zeros(2))) / (2 * eps) for e in np.eye(6)])
    Ju = np.column_stack([(eq14_reference(np.zeros(6), eps * e) - eq14_reference(np.zeros(6),
                          -eps * e)) / (2 * eps) for e in np.eye(2)])
    return Jx, Ju


def _sampled(Jx, Bu, dt):
    aug = np.zeros((6 + Bu.shape[1],) * 2)
    aug[:6, :6], aug[:6, 6:] = Jx, Bu
    E = expm(aug * dt)
    return E[:6, :6], E[:6, 6:]


def test_difference_model_is_the_linearised_exact_step():
    # d z_{k+1} / d (z_k, w_k) of the nonlinear exact step at the origin, by central differences,
    # with w entering as u1 = w (region 1); the sums stay zero so z determines the state.
    step = exact_step(P, DT)
    Ad, Bd = difference_model(P, DT)
    lift = np.linalg.pinv(DIFFERENCE_MAP)  # z -> state with F1 = -F2, a1 = -a2
    eps = 1e-7
    cols = []
    for e in np.eye(4):
        plus = DIFFERENCE_MAP @ step(lift @ (eps * e), np.zeros(2))
        minus = DIFFERENCE_MAP @ step(lift @ (-eps * e), np.zeros(2))
        cols.append((plus - minus) / (2 * eps))
    bcol = (DIFFERENCE_MAP @ step(np.zeros(6), [eps, 0.0])
            - DIFFERENCE_MAP @ step(np.zeros(6), [-eps, 0.0])) / (2 * eps)
    scale = np.array([0.1, 1.0, 100.0, 1.0])
    np.testing.assert_allclose(np.column_stack(cols) * scale[None] / scale[:, None],
                               Ad * scale[None] / scale[:, None], atol=1e-6)
    np.testing.assert_allclose(bcol / scale, Bd[:, 0] / scale, atol=1e-6)


@pytest.mark.parametrize(
    "weights", [LQRWeights(), LQRWeights(velocity=0.0, effort=0.01), LQRWeights(velocity=10.0)]
)
@pytest.mark.parametrize("dt", [0.005, 0.01, 0.02])
def test_sampled_six_state_loop_is_stable_in_both_regions(weights, dt):
    # Region 1 applies u = (w, 0), region 2 u = (0, -w): the full 6-state linearisation of the
    # paper's eq. (14), sampled exactly, must have every discrete eigenvalue inside the circle.
    Jx, Ju = _jacobian_of_eq14()
    lqr = SwitchedLQR(weights, dt)
    K6 = lqr.gain @ DIFFERENCE_MAP  # w = -K6 x
    for sign, column in ((1.0, 0), (-1.0, 1)):
        Ad, Bd = _sampled(Jx, Ju[:, [column]], dt)
        closed = Ad - sign * Bd @ K6
        assert np.abs(np.linalg.eigvals(closed)).max() < 1.0
    assert np.abs(lqr.closed_loop_eigenvalues()).max() < 1.0
    # The open loop it stabilises is unstable: eigenvalue exp(19.24 dt) outside the circle.
    assert np.abs(np.linalg.eigvals(_sampled(Jx, Ju, dt)[0])).max() > np.exp(19.0 * dt)


def test_riccati_solution_satisfies_the_equation():
    lqr = SwitchedLQR()
    from mt_gym.controllers.lqr import lqr_gain

    K, Pm = lqr_gain(P, DT, lqr.weights)
    Ad, Bd = difference_model(P, DT)
    Q, R = lqr.weights.matrices(P)
    residual = Ad.T @ Pm @ Ad - Pm - Ad.T @ Pm @ Bd @ K + Q
    assert np.abs(residual).max() < 1e-8 * np.abs(Pm).max()
    np.testing.assert_allclose(K, lqr.gain)


def test_settles_the_paper_case_within_one_second_at_10_ms():
    env = gym.make("AgonistAntagonist-v0", control_dt=DT)
    traj = rollout(env, SwitchedLQR(), options={"error": 0.05})
    assert not traj.terminated
    assert traj.settling_time(1e-3) <= 1.0
    assert np.all((traj.actions >= 0) & (traj.actions <= 1))
    assert np.all(traj.actions.min(axis=1) == 0.0)  # one muscle at a time


def test_default_converges_from_every_feasible_rest_error_matched_design_does_not():
    # The cost-matched design (q_v = 0, r = ρ) is the aggressive one: it diverges from a 10 cm
    # rest error that the default weights bring home.
    env = gym.make("AgonistAntagonist-v0")
    bound = P.error_bound * (1 - 1e-6)
    for e in (bound, -bound):
        traj = rollout(env, SwitchedLQR(), options={"error": e})
        assert not traj.terminated and abs(traj.states[-1, 0]) < 1e-3
    aggressive = SwitchedLQR(LQRWeights(velocity=0.0, effort=BenchmarkCost().effort_weight))
    assert rollout(env, aggressive, options={"error": 0.1}).terminated


def test_predict_single_and_batch():
    lqr = SwitchedLQR()
    env = gym.make("AgonistAntagonist-v0")
    obs, info = env.reset(options={"error": -0.04})
    a, state = lqr.predict(obs)
    assert state is None and a.shape == (2,) and a.dtype == np.float32
    np.testing.assert_allclose(a, lqr.excitation(info["state"]), atol=1e-5)
    assert a[0] == 0.0 and a[1] > 0.0  # negative error: the antagonist pulls
    batch, _ = lqr.predict(np.stack([obs, obs, np.zeros_like(obs)]))
    assert batch.shape == (3, 2)
    np.testing.assert_array_equal(batch[0], a)
    np.testing.assert_array_equal(batch[2], [0.0, 0.0])


def test_control_period_mismatch_warns():
    lqr = SwitchedLQR()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lqr.check_control_period(0.01)
    with pytest.warns(ControlPeriodMismatchWarning):
        lqr.check_control_period(0.001)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"effort": 0.0}, "effort"), ({"velocity": -1.0}, "velocity"),
     ({"error": float("inf")}, "error")],
)
def test_invalid_weights_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        LQRWeights(**kwargs)


def test_invalid_controller_arguments_raise():
    with pytest.raises(ValueError, match="control_dt"):
        SwitchedLQR(control_dt=0.0)
    with pytest.raises(ValueError, match="no stabilising|does not stabilise"):
        SwitchedLQR(LQRWeights(error=0.0))  # the error mode is then undetectable


def _tune_module():
    spec = importlib.util.spec_from_file_location("tune_lqr", ROOT / "baselines/tune_lqr.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("tune_lqr", module)  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module


def test_weight_search_around_the_defaults_picks_the_defaults(tmp_path):
    # The defaults are the search's answer: on a grid of the default and its neighbours
    # (x/÷ the search's own grid ratios) the script chooses the default again.
    tune = _tune_module()
    w = LQRWeights()
    qv = [w.velocity / 10**0.25, w.velocity, w.velocity * 10**0.25]
    r = [w.effort / 10 ** (1 / 3), w.effort, w.effort * 10 ** (1 / 3)]
    docs = tmp_path / "controllers.md"
    docs.write_text("# Controllers\n\n<!-- tune_lqr:start -->\nold\n<!-- tune_lqr:end -->\ntail\n")
    args = tune.Args(velocity_weights=qv, effort_weights=r, out_dir=str(tmp_path / "lqr"),
                     update_readme=str(docs))
    result = tune.main(args)
    assert result["best"]["velocity_weight"] == pytest.approx(w.velocity)
    assert result["best"]["effort_weight"] == pytest.approx(w.effort)
    assert result["best"]["covers_feasible_range"]
    # The batched simulation of the script and the env agree on the paper's case.
    assert result["best"]["paper_case_cost"] == pytest.approx(
        result["best_paper_case_cost_via_env"], rel=1e-5)
    stored = json.loads((tmp_path / "lqr/tune_lqr.json").read_text())
    assert stored["best"] == result["best"]
    text = docs.read_text()
    assert "old" not in text and text.endswith("tail\n") and "weight search" in text
    assert not list((tmp_path / "lqr").glob("*.tmp"))
