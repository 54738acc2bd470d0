"""Shared fixtures and independent references for the tests."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

#: Runs in a venv of its own with gymnax's gymnasium (tests/packaging/check_gymnax.sh), not here:
#: the doctest collection must not import it.
collect_ignore = ["packaging/check_gymnax.py"]

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

#: Typical magnitudes (x̃1 [m], x2 [m/s], F1, F2 [N], a1, a2) used to scale deviations.
TYPICAL = np.array([0.05, 0.05, 1.0, 1.0, 0.01, 0.01])


def eq14_reference(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Eq. (14) written out term by term from the paper's printed numbers, independent of
    mt_gym.plant (lengths used in metres, see the module docstring of mt_gym/plant/params.py)."""
    L0M, LsT, F0M, tau_c, t_act, t_dact, M, Fv = 0.2703, 0.0604, 101.58, 0.1, 0.015, 0.05, 3.8, 1.0
    Vm = L0M / tau_c
    beta = t_act / t_dact
    c1, c2, c3 = beta / t_act, (1 - beta) / t_act, 1 / t_act
    e, v, F1, F2, a1, a2 = x
    return np.array(
        [
            -v,
            (F1 - F2 - Fv * v) / M,
            30 * F0M / LsT * v + 30 * F0M * Vm / LsT * a1 - 30 * Vm / LsT * F1,
            -30 * F0M / LsT * v + 30 * F0M * Vm / LsT * a2 - 30 * Vm / LsT * F2,
            (c3 - c2 * a1) * u[0] - c1 * a1,
            (c3 - c2 * a2) * u[1] - c1 * a2,
        ]
    )


def stabilising_gain(dt: float) -> np.ndarray:
    """Discrete LQR gain on the signed excitation ``w = u1 - u2`` for the linearisation of
    eq. (14) at the origin, computed with scipy only (a test-side reference feedback)."""
    eps = 1e-6
    Jx = np.column_stack(
        [(eq14_reference(eps * e, np.zeros(2)) - eq14_reference(-eps * e, np.zeros(2))) / (2 * eps)
         for e in np.eye(6)]
    )
    Bw = np.zeros((6, 1))
    Bw[4, 0], Bw[5, 0] = 1 / 0.015, -1 / 0.015
    aug = np.zeros((7, 7))
    aug[:6, :6], aug[:6, 6:] = Jx, Bw
    E = expm(aug * dt)
    Ad, Bd = E[:6, :6], E[:6, 6:]
    Q = np.diag(1.0 / TYPICAL**2)
    R = np.array([[1e2]])
    P = solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def relative_deviation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest ``|a - b|`` relative to ``max(|b|, TYPICAL)``, component-wise: round-off size."""
    return float(np.max(np.abs(np.asarray(a) - b) / np.maximum(np.abs(b), TYPICAL)))


@pytest.fixture(params=["compiled", "numpy"])
def kernel_mode(request, monkeypatch):
    """Run a test with the compiled kernel (where built) and with the numpy step forced by
    ``MT_GYM_KERNEL=numpy``, the fallback."""
    from mt_gym.plant import compiled

    if request.param == "numpy":
        monkeypatch.setenv(compiled.ENV_VAR, "numpy")
    else:
        monkeypatch.delenv(compiled.ENV_VAR, raising=False)
    return request.param


#: Wording by which a generated report would judge a result against a target instead of stating
#: it: a verdict on a target ("... met", a goal), a success threshold read as a pass, or a line
#: about a family that is absent.
_JUDGEMENT = re.compile(r"\b(?:NOT )?met\b|\bgoals?\b|at least 95\s?%|\bno trained agents\b")


def judgements(text: str) -> list[str]:
    """The judging wording of :data:`_JUDGEMENT` that ``text`` holds: a report states figures
    only."""
    return _JUDGEMENT.findall(text)


def over_shipped_agents(env_id: str):
    """Decorator: a test of the committed results parametrised over the shipped agents of
    ``env_id`` (argument ``folder``), skipped where there are none; the test gets torch with one
    thread (loading an agent needs the rl extra) through the ``torch_one_thread`` fixture."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "agents"
    folders = sorted(p for p in root.glob(f"*/{env_id}_*") if (p / f"{env_id}.zip").is_file())

    def decorate(test):
        test = pytest.mark.parametrize("folder", folders,
                                       ids=lambda p: f"{p.parent.name}-{p.name}")(test)
        test = pytest.mark.skipif(not folders, reason=f"no shipped agents of {env_id}")(test)
        test = pytest.mark.usefixtures("torch_one_thread")(test)
        return pytest.mark.committed(test)

    return decorate


@pytest.fixture
def torch_one_thread():
    """torch (skipping without the rl extra), on one CPU thread."""
    torch = pytest.importorskip("torch")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield torch
    torch.set_num_threads(threads)
