"""Tests of the stability certificate (mt_gym.analysis.certificate) on controllers whose
answers are known in closed form."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh, expm

pytest.importorskip("cvxpy")

from mt_gym.analysis.attraction_discrete import (  # noqa: E402
    counterexample_search,
    monte_carlo_region,
)
from mt_gym.analysis.certificate import certify  # noqa: E402
from mt_gym.analysis.equilibrium import MEMORY_REASON, closed_loop_map  # noqa: E402
from mt_gym.analysis.lyapunov import common_discrete_lyapunov  # noqa: E402
from mt_gym.analysis.sampled import discretized_closed_loop, sampled_spectral_radius  # noqa: E402
from mt_gym.analysis.stability import closed_loop_matrices, decay_rate  # noqa: E402
from mt_gym.controllers import SwitchedLQR, SwitchedTanhPD  # noqa: E402
from mt_gym.controllers.lqr import DIFFERENCE_MAP, difference_model  # noqa: E402
from mt_gym.plant import PlantParams  # noqa: E402
from mt_gym.task import from_observation, observation_scale  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PARAMS = PlantParams()
SCALE = observation_scale(PARAMS)

warnings.filterwarnings("ignore", message="Solution may be inaccurate")


class LinearSigned:
    """``w = -G z`` on the difference coordinates, split as the LQR splits it; ``push`` adds a
    ramp towards larger |x̃1| beyond ``onset`` (a planted misbehaviour)."""

    def __init__(self, gain: np.ndarray, control_dt: float, onset: float | None = None) -> None:
        self.gain, self.control_dt, self.onset = np.asarray(gain, float), control_dt, onset

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        x = from_observation(np.atleast_2d(obs), SCALE)
        w = -(x @ DIFFERENCE_MAP.T) @ self.gain[0]
        if self.onset is not None:
            ramp = np.clip((np.abs(x[:, 0]) - self.onset) / (0.2 * self.onset), 0.0, 1.0)
            w = w - ramp * np.sign(x[:, 0])
        u = np.stack((np.clip(w, 0, 1), np.clip(-w, 0, 1)), axis=-1).astype(np.float32)
        return (u[0] if single else u), None


def _contraction(P, As):
    """Independent re-check: max_i λmax(P⁻¹ A_iᵀ P A_i), the worst factor V(A_i x) / V(x)."""
    return max(float(eigh(A.T @ P @ A, P, eigvals_only=True)[-1]) for A in As)


@pytest.fixture(scope="module")
def lqr_certificate():
    return certify(SwitchedLQR(), name="lqr", region=False)


def test_lqr_linearisation_is_its_designed_closed_loop(lqr_certificate):
    cert, lqr = lqr_certificate, SwitchedLQR()
    Ad, Bd = difference_model(PARAMS, lqr.control_dt)
    A_cl = Ad - Bd @ lqr.gain
    assert cert.structure == "signed" and len(cert.modes) == 2
    np.testing.assert_allclose(cert.equilibrium, 0.0, atol=1e-12)
    for A in cert.modes:
        # both sides of the switch drive the difference coordinates by the designed matrix
        np.testing.assert_allclose(DIFFERENCE_MAP @ A, A_cl @ DIFFERENCE_MAP,
                                   rtol=1e-6, atol=1e-7 * np.abs(A_cl).max())
    designed = np.abs(np.linalg.eigvals(A_cl)).max()
    # the sums F1 + F2, a1 + a2 decay on their own, at the slowest e^{-c1 h}
    sums = np.exp(-PARAMS.muscle1.c1 * lqr.control_dt)
    assert cert.spectral_radii == pytest.approx([max(designed, sums)] * 2, rel=1e-6)


def test_lqr_lyapunov_certificate_rechecks_with_eigenvalues(lqr_certificate):
    cert = lqr_certificate
    assert cert.certified and cert.stable
    assert np.linalg.eigvalsh(cert.lyapunov.P).min() > 0.0
    factor = _contraction(cert.lyapunov.P, cert.modes)
    assert factor < 1.0
    assert cert.decay_rate == pytest.approx(-np.log(factor) / (2 * cert.control_dt), rel=1e-6)
    # no quadratic function certifies more than the slowest mode allows
    assert cert.decay_rate <= -np.log(max(cert.spectral_radii)) / cert.control_dt * (1 + 1e-9)


def test_pd_certificate_agrees_with_sampled_analysis():
    pd = SwitchedTanhPD()
    cert = certify(pd, name="pd", region=False, settle_time=0.01)
    assert cert.control_dt == pd.control_dt == 1e-3
    Ad1, Ad2 = discretized_closed_loop(PARAMS, pd, pd.control_dt)
    for A, ref in zip(cert.modes, (Ad1, Ad2), strict=True):
        np.testing.assert_allclose(A, ref, rtol=1e-7, atol=1e-8 * np.abs(ref - np.eye(6)).max())
    # and the paper's continuous modes (22): A_i ≈ expm(A_ci h) to first order in h
    for A, Ac in zip(cert.modes, closed_loop_matrices(PARAMS, pd), strict=True):
        step = np.abs(A - np.eye(6)).max()
        assert np.abs(A - expm(Ac * pd.control_dt)).max() < 1e-3 * step
    spectral = -np.log(sampled_spectral_radius(PARAMS, pd, pd.control_dt)) / pd.control_dt
    assert cert.certified
    assert 0.95 * spectral <= cert.decay_rate <= spectral * (1 + 1e-9)
    assert _contraction(cert.lyapunov.P, cert.modes) < 1.0


def test_pd_certified_decay_tends_to_the_continuous_one():
    # sampled ten times faster, the certificate approaches the paper's decay rate of (22)
    cert = certify(SwitchedTanhPD(), control_dt=1e-4, region=False, settle_time=1e-3)
    alpha = decay_rate(closed_loop_matrices(PARAMS, SwitchedTanhPD()))
    assert cert.certified
    assert 0.9 * alpha < cert.decay_rate <= alpha


def test_unstable_linear_policy_is_reported_unstable():
    lqr = SwitchedLQR()
    policy = LinearSigned(-lqr.gain, lqr.control_dt)  # the LQR's feedback, reversed
    cert = certify(policy, name="reversed", region=True)
    Ad, Bd = difference_model(PARAMS, lqr.control_dt)
    expected = np.abs(np.linalg.eigvals(Ad + Bd @ lqr.gain)).max()
    assert expected > 1.0
    assert not cert.stable and not cert.certified and cert.region is None
    assert max(cert.spectral_radii) == pytest.approx(expected, rel=1e-6)
    assert "unstable" in cert.reason and "leaves the task" in cert.reason
    assert np.isnan(cert.decay_rate)


def test_gradient_disagreement_beyond_the_threshold_gives_no_proof():
    from mt_gym.analysis.equilibrium import GRADIENT_AGREEMENT

    lqr = SwitchedLQR()
    policy = LinearSigned(lqr.gain, lqr.control_dt)
    exact = -(lqr.gain[0] @ DIFFERENCE_MAP) * SCALE  # ∂w/∂obs of the linear policy

    def agrees(obs):
        return exact

    def wrong(obs):  # three times the threshold off in its largest entry
        g = exact.copy()
        k = int(np.argmax(np.abs(g)))
        g[k] *= 1.0 + 3.0 * GRADIENT_AGREEMENT
        return g

    good = certify(policy, name="good", gradient=agrees, region=False)
    assert good.certified and good.gradient_discrepancy < 0.1 * GRADIENT_AGREEMENT
    assert good.status == "linearisation proved, region not estimated"
    bad = certify(policy, name="bad", gradient=wrong, region=False)
    assert not bad.certified and bad.status == "not proved"
    assert bad.gradient_discrepancy == pytest.approx(3.0 * GRADIENT_AGREEMENT, rel=0.05)
    assert "disagree" in bad.reason and "no proof" in bad.statement()


@pytest.fixture(scope="module")
def planted():
    lqr = SwitchedLQR()
    policy = LinearSigned(lqr.gain, lqr.control_dt, onset=0.01)
    cert = certify(policy, name="planted", region=False)
    # the rounder P at half the fastest decay, whose level sets hold the LQR's own large region
    rounder = common_discrete_lyapunov(cert.modes, cert.control_dt, decay=0.5 * cert.decay_rate)
    assert rounder.verified
    return policy, cert, rounder, closed_loop_map(policy, PARAMS, lqr.control_dt)


def _is_violation(F, x_star, P, x):
    d0, d1 = x - x_star, F(x) - x_star
    return d1 @ P @ d1 >= d0 @ P @ d0


def test_planted_counterexample_is_found_by_the_search(planted, lqr_certificate):
    policy, cert, lyap, F = planted
    # the misbehaviour is away from the target: the linear certificate is the LQR's
    assert cert.certified and cert.spectral_radii == pytest.approx(lqr_certificate.spectral_radii)
    P = lyap.P
    # a level whose ellipsoid reaches |x̃1| = 0.02 m, deep into the ramp, and one inside 8 mm
    reach = np.sqrt(np.linalg.inv(P)[0, 0])
    inside = counterexample_search(F, cert.equilibrium, lyap, (0.008 / reach) ** 2,
                                   PARAMS, n_directions=50, n_starts=8)
    assert inside is None
    hit = counterexample_search(F, cert.equilibrium, lyap, (0.02 / reach) ** 2, PARAMS,
                                n_directions=50, n_starts=8)
    assert hit is not None
    x, ratio = hit
    assert ratio >= 1.0 and _is_violation(F, cert.equilibrium, P, x)
    assert abs(x[0]) > 0.01  # in the planted region


def test_planted_counterexample_bounds_the_region(planted):
    policy, cert, lyap, F = planted
    region = monte_carlo_region(F, cert.equilibrium, lyap, PARAMS, n_directions=300)
    assert region.counterexample is not None
    assert _is_violation(F, cert.equilibrium, lyap.P, region.counterexample)
    assert abs(region.counterexample[0]) > 0.01  # the planted misbehaviour, not the LQR's own
    assert 0.0 < region.rest_error < 0.012
    # what the region claims re-checks on a fresh sample and search of its level
    assert counterexample_search(F, cert.equilibrium, lyap, region.level, PARAMS,
                                 n_directions=300, seed=7) is None


def test_certify_needs_a_control_period():
    with pytest.raises(ValueError, match="control_dt"):
        certify(LinearSigned(SwitchedLQR().gain, None), region=False)  # type: ignore[arg-type]


def test_run_certify_writes_table_with_benchmark_scores(tmp_path):
    pytest.importorskip("matplotlib")
    pytest.importorskip("gymnasium")
    from mt_gym.benchmark.certify import CertifyConfig, run_certify

    readme = tmp_path / "README.md"
    readme.write_text("# title\n<!-- certify:start -->\n<!-- certify:end -->\n")
    config = CertifyConfig(out_dir=str(tmp_path / "out"), agents_dir="", n_directions=50,
                           update_readme=str(readme), progress=False,
                           benchmark_dir=str(ROOT / "results/benchmark"),
                           robustness_dir=str(ROOT / "results/robustness"))
    summary = run_certify(config)
    rows = {r["name"]: r for r in summary["controllers"]}
    assert set(rows) == {"pd-1ms", "lqr"}
    bench = json.loads((ROOT / "results/benchmark/summary.json").read_text())
    for run in bench["runs"]:
        if run["name"] in rows:
            assert rows[run["name"]]["success"] == run["success_rate"]
            assert rows[run["name"]]["J_mean"] == run["J_mean"]
    text = (tmp_path / "out/certify.md").read_text()
    assert "| pd-1ms | 1 |" in text and "| lqr | 10 |" in text
    assert "LINEARISATION PROVED" in text and "certified |" not in text
    for name in ("pd-1ms", "lqr"):
        assert rows[name]["status"].startswith("linearisation proved, Monte-Carlo region holds rest "
                                               "starts up to ")
        assert "|" not in rows[name]["status"]  # a table cell
        assert f"| {rows[name]['status']} |" in text
    assert (tmp_path / "out/certify.png").stat().st_size > 0
    block = readme.read_text()
    assert block.startswith("# title\n") and "<!-- certify:start -->" in block
    assert "](out/certify.png)" in block and "| lqr | 10 |" in block
    with pytest.raises(ValueError, match="overwrite"):
        run_certify(config)


def test_shipped_ppo_agent_certificate():
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from mt_gym.rl.loading import load_agent

    folder = ROOT / "agents/ppo/AgonistAntagonist-v0_1"
    if not folder.is_dir():
        pytest.skip("no shipped agent")
    agent = load_agent(folder)
    cert = certify(agent, control_dt=0.01, name=agent.name,
                   gradient=agent.signed_excitation_gradient, region=False)
    assert cert.structure == "signed" and len(cert.modes) == 2
    assert cert.equilibrium_residual < 1e-6 and abs(cert.signal) < 1e-6
    assert abs(cert.offset) < 1e-3  # it rests inside the benchmark's 1 mm band
    assert cert.gradient_discrepancy < 1e-3
    if not cert.certified:
        assert cert.reason
        return
    assert _contraction(cert.lyapunov.P, cert.modes) < 1.0
    F = closed_loop_map(agent, PARAMS, 0.01)
    region = monte_carlo_region(F, cert.equilibrium, cert.lyapunov, PARAMS, n_directions=100,
                            n_starts=4, n_iterations=20, max_rounds=2)
    if region.counterexample is not None:
        assert _is_violation(F, cert.equilibrium, cert.lyapunov.P, region.counterexample)


def test_an_agent_that_remembers_its_excitations_gets_no_certificate():
    """Its loop's state holds the last excitations too: a map of the plant's state alone would
    certify another loop, so there is none, and the reason says so."""
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from mt_gym.rl.loading import load_agent

    folder = ROOT / "agents/ppo/AgonistAntagonistRandomized-v0_41"
    if not folder.is_dir():
        pytest.skip("no shipped agent with history")
    agent = load_agent(folder, "AgonistAntagonistRandomized-v0")
    assert agent.remembers
    cert = certify(agent, control_dt=0.01, name=agent.name)
    assert not cert.certified and cert.reason.startswith(MEMORY_REASON)
    assert not load_agent(ROOT / "agents/ppo/AgonistAntagonist-v0_1").remembers


def test_certify_command_refuses_to_overwrite_and_bad_flags(tmp_path, capsys):
    from mt_gym.benchmark.certify import CertifyConfig
    from mt_gym.cli import main

    (tmp_path / "summary.json").write_text("{}")
    assert main(["certify", "--out-dir", str(tmp_path), "--agents-dir", ""]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "summary.json" in err and "--overwrite" in err
    with pytest.raises(ValueError, match="n_directions"):
        CertifyConfig(n_directions=5)
