"""Tests of mt_gym.analysis against independent references (eigenvalues, exact ZOH, solve_ivp)."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cvxpy")
pytest.importorskip("control")

from mt_gym.analysis import (  # noqa: E402
    PDGains,
    closed_loop_matrices,
    common_lyapunov,
    design_gains,
    discretized_closed_loop,
    is_hurwitz,
    max_stable_period,
    paper_lyapunov_matrix,
    root_locus,
    simulate_linear,
    simulate_nonlinear,
    spectral_abscissa,
    verify_lyapunov,
)
from mt_gym.analysis.attraction import estimate_region_of_attraction, lyapunov_rate  # noqa: E402
from mt_gym.controllers import SwitchedTanhPD  # noqa: E402
from mt_gym.plant import PlantParams, exact_step  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PARAMS = PlantParams()
DEFAULT = PDGains.of(SwitchedTanhPD())

warnings.filterwarnings("ignore", message="Solution may be inaccurate")


@pytest.fixture(scope="module")
def certificate():
    return common_lyapunov(closed_loop_matrices(PARAMS, DEFAULT))


def test_import_mt_gym_does_not_import_analysis():
    code = "import sys, mt_gym; print('mt_gym.analysis' in sys.modules, 'cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_lmi_certificate_verified_for_default_gains(certificate):
    assert certificate.verified
    # Re-check independently in physical coordinates with a congruence by the scaling.
    D = certificate.scale
    Pt = D[:, None] * certificate.P * D[None, :]
    assert np.linalg.eigvalsh(Pt).min() > 0
    for A in closed_loop_matrices(PARAMS, DEFAULT):
        At = A * D[None, :] / D[:, None]
        assert np.linalg.eigvalsh(At.T @ Pt + Pt @ At).max() < 0
    # Along ẋ = A1 x from a random state V decays at least at the certified rate.
    from scipy.linalg import expm

    x0 = np.random.default_rng(0).standard_normal(6) * D
    A1, _ = closed_loop_matrices(PARAMS, DEFAULT)
    for t in (0.5, 2.0, 10.0):
        xt = expm(A1 * t) @ x0
        bound = certificate.V(x0) * np.exp(-2 * certificate.certified_decay_rate * t)
        assert certificate.V(xt) <= bound * (1 + 1e-6)


def test_non_hurwitz_gain_reported_and_not_certified():
    As = closed_loop_matrices(PARAMS, PDGains(kp=0.01, kv=0.1))  # kv too small: negative damping
    assert not is_hurwitz(As)
    assert spectral_abscissa(As) > 0
    cert = common_lyapunov(As)
    assert not cert.verified


def test_hurwitz_matches_eigenvalues_and_identical_actuators_share_spectrum():
    A1, A2 = closed_loop_matrices(PARAMS, DEFAULT)
    assert is_hurwitz([A1, A2])
    assert np.allclose(np.sort_complex(np.linalg.eigvals(A1)), np.sort_complex(np.linalg.eigvals(A2)))


def test_default_gains_are_what_design_returns():
    d = design_gains(PARAMS)
    assert d.gains == DEFAULT
    assert d.certificate.verified
    assert d.decay_rate > 0.9 * d.best_decay_rate
    # The maximum lies at small kp: the design gave up decay for stiffness.
    assert d.best_gains.kp < DEFAULT.kp


def test_design_rejects_bad_range():
    with pytest.raises(ValueError, match="kp_range"):
        design_gains(PARAMS, kp_range=(1.0, 0.1))


def test_root_locus_matches_eigenvalues():
    values = np.array([DEFAULT.kp / 3, DEFAULT.kp, 3 * DEFAULT.kp])
    for region in (1, 2):
        for gain in ("kp", "kv"):
            vals = values if gain == "kp" else values / DEFAULT.kp * DEFAULT.kv
            rl = root_locus(PARAMS, DEFAULT, region=region, gain=gain, values=vals)
            for v, poles in zip(vals, rl.poles, strict=True):
                g = PDGains(**{**DEFAULT.__dict__, gain: float(v)})
                ref = np.linalg.eigvals(closed_loop_matrices(PARAMS, g)[region - 1])
                assert np.allclose(np.sort_complex(poles), np.sort_complex(ref), rtol=1e-6, atol=1e-6)


def test_zoh_matches_exact_plant_step():
    # Independent reference: the plant's closed-form step, linearised by finite differences.
    h, eps = 1e-3, 1e-7
    step = exact_step(PARAMS, h)
    Ad1, _ = discretized_closed_loop(PARAMS, DEFAULT, h)
    x = np.random.default_rng(1).standard_normal(6) * np.array([1e-3, 1e-3, 1e-2, 1e-2, 1e-5, 1e-5])
    pd = DEFAULT.kp * x[0] - DEFAULT.kv * x[1]
    u = np.array([DEFAULT.mu1 * pd, 0.0])
    # Linear in (x, u) around the origin: scale by eps to stay in the linear regime.
    ref = step(eps * x, eps * np.abs(u)) / eps if pd >= 0 else None
    if ref is not None:
        assert np.allclose(Ad1 @ x, ref, rtol=1e-5, atol=1e-9)
    Jx = np.column_stack([step(eps * e, np.zeros(2)) / eps for e in np.eye(6)])
    Ad_zero = discretized_closed_loop(PARAMS, PDGains(kp=1e-12, kv=1e-12), h)[0]
    assert np.allclose(Jx, Ad_zero, rtol=1e-6, atol=1e-6)


def test_sampled_data_limit_between_1_and_5_ms():
    h = max_stable_period(PARAMS, DEFAULT, n_scan=60)
    assert 1e-3 < h < 5e-3
    assert SwitchedTanhPD().control_dt <= h


@pytest.fixture(scope="module")
def trajectories():
    return (simulate_nonlinear(PARAMS, DEFAULT, t_final=40.0, n_samples=801),
            simulate_linear(PARAMS, DEFAULT, t_final=40.0, n_samples=801))


def test_continuous_simulation_converges_with_excitations_in_unit_interval(trajectories):
    for tr in trajectories:
        assert np.all((tr.u >= 0.0) & (tr.u <= 1.0))
        assert abs(tr.x[-1, 0]) < 1e-3
        assert tr.settling_time() < 40.0
        assert len(tr.switch_times) > 0
    # (18) and (22) agree closely for this small initial error.
    nl, lin = trajectories
    assert np.max(np.abs(np.interp(lin.t, nl.t, nl.x[:, 0]) - lin.x[:, 0])) < 2e-3


def test_lyapunov_function_decreases_along_linear_loop(trajectories, certificate):
    V = certificate.V(trajectories[1].x)
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    assert V[-1] < 1e-3 * V[0]


def test_linear_simulation_matches_matrix_exponential(trajectories):
    # With identical actuators both regions drive (x̃1, x2) identically, so x̃1 follows e^{A1 t}.
    from scipy.linalg import expm

    lin = trajectories[1]
    A1, _ = closed_loop_matrices(PARAMS, DEFAULT)
    x0 = lin.x[0]
    for k in (100, 400, 800):
        assert np.isclose((expm(A1 * lin.t[k]) @ x0)[0], lin.x[k, 0], rtol=1e-5, atol=1e-9)


def test_paper_P_reading_is_symmetric_and_checked(certificate):
    A = closed_loop_matrices(PARAMS, DEFAULT)
    for s in (-1.0, 1.0):
        P = paper_lyapunov_matrix(s)
        assert np.allclose(P, P.T)
        c = verify_lyapunov(P, A)
        assert c.verified == (c.p_min_eig > c.tolerance and max(c.lmi_max_eig) < -c.tolerance)


def test_region_of_attraction_sampled_level_has_negative_rate(certificate):
    roa = estimate_region_of_attraction(PARAMS, DEFAULT, certificate, n_directions=200,
                                        n_refine=1, n_bisect=2)
    assert roa.level > 0
    # Independent re-sampling inside the level set: V̇ < 0 there.
    rng = np.random.default_rng(7)
    D = certificate.scale
    L = np.linalg.cholesky(D[:, None] * certificate.P * D[None, :])
    w = rng.standard_normal((500, 6))
    w *= (rng.uniform(0, 1, (500, 1)) ** (1 / 6)) / np.linalg.norm(w, axis=1, keepdims=True)
    x = np.sqrt(roa.level) * np.linalg.solve(L.T, w.T).T * D
    assert np.all(certificate.V(x) <= roa.level * (1 + 1e-9))
    assert np.all(lyapunov_rate(PARAMS, DEFAULT, certificate.P, x) < 0)
    if roa.first_violation is not None:
        assert lyapunov_rate(PARAMS, DEFAULT, certificate.P, roa.first_violation) >= 0


def test_invalid_gains_raise_naming_field():
    with pytest.raises(ValueError, match="PDGains.kv"):
        PDGains(kp=0.01, kv=float("nan"))


def test_reproduce_end_to_end(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("head\n<!-- reproduce:start -->\nold\n<!-- reproduce:end -->\ntail\n")
    from mt_gym.cli.reproduce import ReproduceConfig, run

    run(ReproduceConfig(out_dir=str(tmp_path / "out"), quick=True, update_readme=str(readme)))
    out = tmp_path / "out"
    for name in ("fig4_position_error.png", "fig5_u1.png", "fig6_u2.png", "fig7_lyapunov.png",
                 "root_locus.png", "sampled_data.png"):
        assert (out / name).stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert "verified: **True**" in report and "largest stable control period" in report
    # The corrected statements, with the numbers the analysis functions compute.
    from mt_gym.analysis import centimetre_reading, max_certified_decay, maximise_decay_rate, paper_p_gains

    assert "## The best decay rate is a maximum" in report
    assert f"has the maximum **{maximise_decay_rate(PARAMS).decay_rate:.6f} 1/s**" in report
    best = max_certified_decay(closed_loop_matrices(PARAMS, DEFAULT))
    assert f"**γ = {best.certified_decay_rate:.5f} 1/s**" in report
    assert f"Its minimum is **{paper_p_gains(PARAMS).least_violation:+.3e}** > 0" in report
    assert "no PD gains stabilise (22)" in report and "unstabilis" not in report
    assert f"gain-free coefficient {centimetre_reading(PARAMS).negative_gain_free:.3e}" in report
    assert "| 10 | 20 | 50 | 3.83 | — |" in report  # leaves the feasible range at 10 ms
    text = readme.read_text()
    assert text.startswith("head\n") and text.endswith("tail\n") and "old" not in text
    assert "Reproducing the paper" in text and "out/fig4_position_error.png" in text
    # The committed report says what this run computes, where the quick run computes the same.
    committed = (ROOT / "results/paper/report.md").read_text()
    for title in QUICK_INDEPENDENT_SECTIONS:
        assert _section(report, title) == _section(committed, title), title
    sampled = "## Sampled-data limit (zero-order hold)"
    assert _section(report, sampled)[:2] == _section(committed, sampled)[:2]


#: The sections of ``results/paper/report.md`` that ``mt-gym reproduce --quick`` computes as
#: the full run does (gains, eigenvalues, the LMI and its re-solves, P (26), the lengths in cm;
#: the first two lines of the sampled-data limit). The full run takes many minutes; the quick
#: one changes only the simulations, the past-the-limit table and the region of attraction.
QUICK_INDEPENDENT_SECTIONS = (
    "## Parameters (SI; lengths used as printed, in metres)",
    "## Gains",
    "## The best decay rate is a maximum",
    "## Eigenvalues of eq. (22) [1/s]",
    "## Common Lyapunov function V = xᵀPx (LMI, cvxpy/Clarabel, balanced states)",
    "### The largest certified decay rate",
    "### The damaged P of eq. (26)",
    "## Lengths read in centimetres (`centimetre_reading`)",
)


def _section(text: str, title: str) -> list[str]:
    """The lines under the heading ``title``, up to the next heading."""
    lines = text.splitlines()
    assert title in lines, title
    body = []
    for line in lines[lines.index(title) + 1:]:
        if line.startswith("#"):
            break
        body.append(line)
    return [line for line in body if line]
