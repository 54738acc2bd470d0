"""Benchmark: the case set, the metrics against independent sums, the agent hook with a
torch-free agent, a 2-case end-to-end run with freshly trained tiny agents, and the shipped
agents against ``agents/README.md``. Only the tests with trained agents need the ``rl`` extra."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401
from mt_gym.benchmark import BenchmarkConfig, run_benchmark
from mt_gym.benchmark.cases import benchmark_cases, selection_cases, validation_states
from mt_gym.benchmark.exported import EXPORTED_FAMILIES
from mt_gym.benchmark.metrics import METRIC_NAMES, episode_metrics
from mt_gym.benchmark.report import QUICK_CASES
from mt_gym.cost import BenchmarkCost
from mt_gym.evaluation import Trajectory, rollout
from mt_gym.plant import PlantParams
from mt_gym.task import TerminationLimits, validate_state

from .conftest import judgements, over_shipped_agents

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"


# -- case set ------------------------------------------------------------------------------------

def test_case_set_is_fixed_varied_valid_and_held_out():
    cases = benchmark_cases()
    states = np.array([c.state for c in cases])
    assert len(cases) >= 50 and len({c.name for c in cases}) == len(cases)
    np.testing.assert_array_equal(states, [c.state for c in benchmark_cases()])  # seeded
    paper = next(c for c in cases if c.name == "paper")
    np.testing.assert_array_equal(paper.state, [0.05, 0, 0, 0, 0, 0])
    bound = max(-PlantParams().error_range[0], PlantParams().error_range[1])
    assert np.abs(states[:, 0]).max() > 0.9 * bound and np.abs(states[:, 0]).min() < 1e-3
    assert (np.abs(states[:, 1]) > 0.05).sum() >= 10  # moving starts
    assert (states[:, 4:] > 0.05).any(axis=1).sum() >= 10  # active muscles
    for x in states:
        validate_state(x, PlantParams(), TerminationLimits())
    sel = np.array([c.state for c in selection_cases()])
    for other in (validation_states(far=True), sel):
        dist = np.abs(states[:, None, :] - other[None, :, :]).max(axis=-1)
        assert dist.min() > 1e-3  # no validation or selection state is (near) a benchmark case
    far = validation_states(far=True)
    assert np.abs(sel[:, None, :] - far[None, :, :]).max(axis=-1).min() > 1e-3
    for x in sel:
        validate_state(x, PlantParams(), TerminationLimits())


# -- metrics against direct sums -----------------------------------------------------------------

def test_metrics_match_independent_sums(rng):
    h, n = 0.01, 300
    t = h * np.arange(n + 1)
    e = 0.04 * np.exp(-5 * t) * np.cos(9 * t)
    states = np.zeros((n + 1, 6))
    states[:, 0] = e
    u = rng.uniform(0, 0.3, (n, 2))
    traj = Trajectory(t, states, u, np.zeros(n), terminated=False, truncated=True)
    m = episode_metrics(traj, BenchmarkCost())
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * h))  # noqa: E731
    assert m["ise"] == pytest.approx(trap(e**2), rel=1e-12)
    assert m["iae"] == pytest.approx(trap(np.abs(e)), rel=1e-12)
    assert m["effort"] == pytest.approx(h * float((u**2).sum()), rel=1e-12)
    assert m["coactivation"] == pytest.approx(h * float(u.min(axis=1).sum()), rel=1e-12)
    assert m["J"] == pytest.approx(trap(e**2) / 0.13515**2 + 0.01 * h * float((u**2).sum()),
                                   rel=1e-4)
    assert m["overshoot"] == pytest.approx(-e.min(), rel=1e-12)
    # the last second is t = 2.00 ... 3.00 s: samples 200 to 300
    assert m["rms_final"] == pytest.approx(float(np.sqrt(np.mean(e[200:] ** 2))), rel=1e-12)
    last_out = np.flatnonzero(np.abs(e) > 1e-3)[-1]
    assert m["settling_time"] == pytest.approx(t[last_out + 1])
    assert m["success"] == 1.0
    states2 = states.copy()
    states2[-10, 0] = 2e-3  # out of the band inside the last 0.5 s
    assert episode_metrics(Trajectory(t, states2, u, np.zeros(n), False, True),
                           BenchmarkCost())["success"] == 0.0
    with pytest.raises(ValueError, match="band"):
        episode_metrics(traj, BenchmarkCost(), band=0.0)


def test_terminated_episode_never_succeeds_and_pays_for_the_horizon():
    env = gym.make(ENV)
    traj = rollout(env, _Constant([1.0, 0.0]), options={"error": 0.05})
    assert traj.terminated
    m = episode_metrics(traj, BenchmarkCost())
    assert m["success"] == 0.0 and math.isinf(m["settling_time"])
    assert m["J"] > 0.9 * 3.0 * (1.0 - len(traj.actions) / 300)


class _Constant:
    def __init__(self, u):
        self.u = np.asarray(u, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.u.copy(), None


# -- end to end ----------------------------------------------------------------------------------

class _HookAgent(_Constant):
    """A torch-free agent through the benchmark's hook: a constant policy with a config."""

    def __init__(self, u, seed, folder):
        super().__init__(u)
        self.name = f"ppo-{seed}"
        self.config = {"algo": "ppo", "seed": seed,
                       "hyperparams": {"env_kwargs": {"control_dt": 0.02}}}
        self.files = {"model": folder / f"{ENV}.zip", "evaluations": folder / "evaluations.npz"}


def test_agents_enter_through_the_hook_without_the_rl_extra(tmp_path):
    agent = _HookAgent([0.0, 0.0], 4, tmp_path / "ppo" / f"{ENV}_4")
    out = tmp_path / "bench"
    summary = run_benchmark(BenchmarkConfig(agents_dir="", out_dir=str(out), max_cases=2,
                                            optimal=False, update_readme="", save_trajectories="none",
                                            progress=False), [agent])
    rows = [r for r in csv.DictReader((out / "benchmark.csv").open()) if r["controller"] == "ppo-4"]
    assert [r["case"] for r in rows] == ["paper", "rest+0.0020"]
    assert {r["family"] for r in rows} == {"ppo"} and {r["control_dt"] for r in rows} == {"0.02"}
    # zero excitation: the error is never corrected, so J is the uncontrolled plant's
    env = gym.make(ENV, control_dt=0.02, horizon=3.0, max_episode_steps=150)
    ref = episode_metrics(rollout(env, _Constant([0.0, 0.0]), options={"state": benchmark_cases()[0].state}),
                          BenchmarkCost())
    assert float(rows[0]["J"]) == ref["J"] and summary["families"]["ppo"]["n_seeds"] == 1


@pytest.fixture(scope="module")
def tiny_agents(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    from tests.test_training import train_tiny

    root = tmp_path_factory.mktemp("tiny")
    for algo in ("ppo", "sac"):
        train_tiny(root / algo, algo, seed=7)
    agents = root / "agents"
    agents.mkdir()
    for algo in ("ppo", "sac"):
        (root / algo / "agents" / algo).rename(agents / algo)
    return agents


def test_benchmark_on_two_cases_writes_consistent_outputs(tmp_path, tiny_agents):
    from mt_gym.rl.loading import load_agents

    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- benchmark:start -->\nold\n<!-- benchmark:end -->\n\n## Layout\n")
    out = tmp_path / "bench"
    config = BenchmarkConfig(agents_dir=str(tiny_agents), out_dir=str(out), max_cases=2,
                             optimal_cache=str(tmp_path / "cache"), update_readme=str(readme),
                             save_trajectories="all", progress=False)
    summary = run_benchmark(config, load_agents(config.agents_dir, config.algos))
    for name in ("benchmark.csv", "benchmark.md", "summary.json", "trajectories.npz",
                 "paper_case.png", "learning_curves.png"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "benchmark.csv").open()))
    names = {r["controller"] for r in rows}
    assert {"pd-1ms", "pd-p26-1ms", "pd-10ms", "lqr", "ppo-7", "sac-7", "optimal"} <= names
    assert len(rows) == len(names) * 2 and summary["n_cases"] == 2
    cost = BenchmarkCost()
    traj = np.load(out / "trajectories.npz")
    for r in rows:
        if r["status"] != "ok":
            assert r["controller"] == "optimal" and all(math.isnan(float(r[m])) for m in METRIC_NAMES)
            continue
        for m in ("J", "ise", "iae", "effort", "coactivation", "overshoot"):
            assert math.isfinite(float(r[m])), (r["controller"], m)
        key = f"{r['controller']}/{r['case']}/"
        t, x, u = traj[key + "times"], traj[key + "states"], traj[key + "actions"]
        # recomputed from the saved trajectory, independently of the metrics module
        ise = float(np.sum(0.5 * (x[1:, 0] ** 2 + x[:-1, 0] ** 2) * np.diff(t)))
        assert float(r["ise"]) == pytest.approx(ise, rel=1e-9, abs=1e-15)
        assert float(r["effort"]) == pytest.approx(float(np.diff(t) @ (u**2).sum(1)), rel=1e-9)
        terminated = bool(traj[key + "terminated"])
        assert float(r["J"]) == pytest.approx(cost.evaluate(x, u, t[1] - t[0], terminated))
        assert t[-1] == pytest.approx(3.0) or terminated  # same physical horizon for all
        final = np.abs(x[t >= 2.5 - 1e-9, 0])
        assert float(r["success"]) == float(not terminated and bool(np.all(final < 1e-3)))
        assert float(r["control_dt"]) == pytest.approx(
            1e-3 if r["controller"] in ("pd-1ms", "pd-p26-1ms") else 0.01)
    text = readme.read_text()
    assert "old" not in text and text.endswith("## Layout\n") and "nothing proves it global" in text
    # The README's table has the reader's columns; benchmark.md has them all. Each id shown
    # is defined under its table, with a short label; no goal verdicts, no absent families.
    from mt_gym.benchmark import report
    from mt_gym.benchmark.report import COLUMNS, README_COLUMNS

    full = (out / "benchmark.md").read_text()
    assert "| " + " | ".join(README_COLUMNS) + " |" in text
    assert "| " + " | ".join(COLUMNS) + " |" in full and "| ISE [m²s]" not in text
    for fam in summary["families"]:
        for doc in (text, full):
            assert f"| `{fam}` |" in doc and doc.count(f"* `{fam}` (") == 1, fam
    assert "* `pd-p26-1ms` (tanh-PD, P (26) gains, 1 ms): " in text
    labels = [line.split(" | ")[1] for line in full.splitlines() if line.startswith("| `")]
    assert labels and max(map(len, labels)) <= 30
    for doc in (text, full):
        assert not judgements(doc)
    learned = [r for r in summary["runs"]
               if r["family"] in report.AGENT_FAMILIES and "success_rate" in r]
    shipped = [r for r in learned if r["family"] not in EXPORTED_FAMILIES]
    bests = [report.best_agent(summary), report.best_agent(summary, exported=True)]
    for runs, best in zip((shipped, learned), bests, strict=True):
        assert best in runs and best["success_rate"] == max(r["success_rate"] for r in runs)
        assert best["ratio_median"] == min(r["ratio_median"] for r in runs
                                           if r["success_rate"] == best["success_rate"])
    rule = "(most successes, then the lowest J / J* median)"
    assert f"Best shipped agent {rule}: `{bests[0]['name']}`" in text
    also = f"Best learned controller, exported policies included {rule}: `{bests[1]['name']}`"
    assert (also in text) == (bests[1]["name"] != bests[0]["name"])


def test_missing_optimal_bound_is_reported_not_invented(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mt_gym.optimal", None)  # import fails
    out = tmp_path / "bench"
    with pytest.warns(UserWarning, match="optimal"):
        summary = run_benchmark(BenchmarkConfig(agents_dir="", out_dir=str(out), max_cases=2,
                                              update_readme="", save_trajectories="none",
                                              progress=False))
    rows = [r for r in csv.DictReader((out / "benchmark.csv").open())
            if r["controller"] == "optimal"]
    assert [r["status"] for r in rows] == ["missing", "missing"]
    assert "optimal" not in summary["families"]
    assert "not available" in (out / "benchmark.md").read_text()


# -- shipped agents ------------------------------------------------------------------------------

def _recorded_quick_success() -> dict[str, tuple[int, int]]:
    text = (ROOT / "agents" / "README.md").read_text()
    block = text.split("<!-- agents:start -->")[1].split("<!-- agents:end -->")[0]
    out = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        m = re.fullmatch(r"`(\w+)/AgonistAntagonist-v0_(\d+)`", cells[0]) if cells else None
        if m:
            k, n = cells[6].split("/")
            out[f"{m[1]}/{ENV}_{m[2]}"] = (int(k), int(n))
    return out


@over_shipped_agents(ENV)
def test_shipped_agent_reproduces_its_recorded_success(folder):
    from mt_gym.rl.loading import load_agent

    recorded = _recorded_quick_success()[f"{folder.parent.name}/{folder.name}"]
    assert recorded[1] == QUICK_CASES
    agent = load_agent(folder)
    assert (folder / f"{ENV}.zip").stat().st_size < 500_000
    env = gym.make(ENV)
    cost = BenchmarkCost()
    wins = sum(episode_metrics(rollout(env, agent, options={"state": c.state}), cost)["success"]
               for c in benchmark_cases()[:QUICK_CASES])
    assert (int(wins), QUICK_CASES) == recorded
