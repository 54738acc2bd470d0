"""The optimal-control bound: CasADi step against numpy, optimality against the LQR and against
perturbations, replay through the env, failure reporting, the cache, and the NMPC policy."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("casadi")

import mt_gym  # noqa: E402,F401  (registers the env)
from mt_gym.cost import BenchmarkCost  # noqa: E402
from mt_gym.evaluation import rollout  # noqa: E402
from mt_gym.optimal import (  # noqa: E402
    NMPCPolicy,
    OptimalControlProblem,
    OptimalResult,
    SolverOptions,
    casadi_step,
    load_cached,
    solve_batch,
)
from mt_gym.optimal.batch import cache_key  # noqa: E402
from mt_gym.plant import MusculotendonParams, PlantParams, exact_step  # noqa: E402

P = PlantParams()
DT = 0.01
SHORT = 0.2  # s: short enough that an open-loop replay of the unstable plant stays exact
SCALE = np.array([0.13515, 1.0, 101.58, 101.58, 1.0, 1.0])


@pytest.fixture(scope="module")
def short_problem() -> OptimalControlProblem:
    return OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT))


@pytest.fixture(scope="module")
def solved(short_problem) -> OptimalResult:
    result = short_problem.solve([0.05, 0, 0, 0, 0, 0])
    assert result.success, result.status
    return result


states = st.tuples(
    st.floats(-0.135, 0.135), st.floats(-3, 3), st.floats(-400, 400), st.floats(-400, 400),
    st.floats(0, 1), st.floats(0, 1),
)
excitations = st.tuples(st.floats(0, 1), st.floats(0, 1))


@pytest.mark.parametrize(
    "params, dt",
    [(P, 0.01), (P, 0.001),
     (PlantParams(muscle2=MusculotendonParams(max_isometric_force=80.0, activation_time=0.02)),
      0.02)],
)
@settings(max_examples=40, deadline=None)
@given(x=states, u=excitations)
def test_casadi_step_equals_numpy_step_to_1e_9(params, dt, x, u):
    F = casadi_step(params, dt)
    ours = np.array(F(np.array(x), np.array(u))).ravel()
    ref = exact_step(params, dt)(np.array(x), np.array(u))
    assert np.all(np.abs(ours - ref) <= 1e-9 * (1.0 + np.abs(ref)))


def test_casadi_jacobian_equals_central_differences_of_numpy_step():
    import casadi as ca

    F = casadi_step(P, DT)
    x_sym, u_sym = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    jac = ca.Function("j", [x_sym, u_sym], [ca.jacobian(F(x_sym, u_sym), ca.vertcat(x_sym, u_sym))])
    x0, u0 = np.array([0.03, -0.2, 20.0, 5.0, 0.3, 0.1]), np.array([0.4, 0.2])
    J = np.array(jac(x0, u0))
    step = exact_step(P, DT)
    eps = 1e-6 * np.concatenate((SCALE, [1.0, 1.0]))
    for i in range(8):
        d = np.zeros(8)
        d[i] = eps[i]
        plus = step(x0 + d[:6], u0 + d[6:])
        minus = step(x0 - d[:6], u0 - d[6:])
        # Compared as the response to a perturbation of size eps, in units of the state scale.
        np.testing.assert_allclose(J[:, i] * eps[i] / SCALE, (plus - minus) / 2 / SCALE,
                                   rtol=0, atol=1e-10)


def test_optimum_is_no_worse_than_the_lqr_rollout(short_problem, solved):
    U, X = short_problem.lqr_guess(solved.initial_state)
    lqr_cost = short_problem.cost.evaluate(X, U, DT)
    assert solved.cost <= lqr_cost
    assert solved.cost == pytest.approx(solved.objective, rel=1e-8)
    assert np.all((solved.excitations >= 0) & (solved.excitations <= 1))


def test_optimum_is_no_worse_than_random_feasible_perturbations(short_problem, solved):
    rng = np.random.default_rng(0)
    base = short_problem.cost.evaluate(
        short_problem.rollout(solved.initial_state, solved.excitations), solved.excitations, DT)
    for sigma in (1e-3, 1e-2, 1e-1):
        for _ in range(10):
            U = np.clip(solved.excitations + sigma * rng.standard_normal(solved.excitations.shape),
                        0.0, 1.0)
            X = short_problem.rollout(solved.initial_state, U)
            assert short_problem.cost.evaluate(X, U, DT) >= base - 1e-13


def test_replay_through_the_env_reproduces_the_cost(solved):
    n = solved.horizon_steps
    env = gym.make("AgonistAntagonist-v0", control_dt=DT, horizon=SHORT, max_episode_steps=n)
    traj = rollout(env, solved.policy(), options={"state": solved.initial_state})
    assert traj.truncated and not traj.terminated
    np.testing.assert_allclose(traj.actions, solved.excitations, rtol=0, atol=0)
    np.testing.assert_allclose(traj.states / SCALE, solved.states / SCALE, atol=1e-6)
    assert BenchmarkCost(horizon=SHORT).of_trajectory(traj) == pytest.approx(solved.cost, rel=1e-6)


def test_optimum_over_the_benchmark_horizon_beats_the_lqr():
    ocp = OptimalControlProblem()
    x0 = np.array([0.12, 0, 0, 0, 0, 0])
    result = ocp.solve(x0)
    assert result.success, result.status
    U, X = ocp.lqr_guess(x0)
    assert result.cost < ocp.cost.evaluate(X, U, DT)
    assert result.max_defect <= ocp.options.defect_tol


def test_a_failed_solve_is_reported_as_failed():
    ocp = OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT), options=SolverOptions(max_iter=1))
    result = ocp.solve([0.1, 0, 0, 0, 0, 0])
    assert not result.success
    assert result.cost is None
    assert "Maximum_Iterations" in result.status


def test_invalid_start_state_raises():
    ocp = OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT))
    with pytest.raises(ValueError, match="outside"):
        ocp.solve([0.2, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="max_iter"):
        SolverOptions(max_iter=0)
    with pytest.raises(ValueError, match="horizon"):
        OptimalControlProblem(cost=BenchmarkCost(horizon=0.105))


def test_batch_caches_atomically_and_does_not_resolve(tmp_path, short_problem, monkeypatch):
    starts = [np.array([e, 0, 0, 0, 0, 0]) for e in (0.02, -0.06)]
    first = solve_batch(starts, short_problem, cache_dir=tmp_path, progress=True)
    assert all(r.success for r in first)
    assert len(list(tmp_path.glob("*.npz"))) == 2 and not list(tmp_path.glob("*.tmp"))

    def no_solve(*args, **kwargs):
        raise AssertionError("a cached state was solved again")

    monkeypatch.setattr(short_problem, "solve", no_solve)
    again = solve_batch(starts, short_problem, cache_dir=tmp_path, progress=False)
    for a, b in zip(first, again, strict=True):
        assert a.cost == b.cost and a.status == b.status
        np.testing.assert_array_equal(a.excitations, b.excitations)
        np.testing.assert_array_equal(a.states, b.states)


def test_load_cached_reads_without_solving_or_writing(tmp_path, short_problem, monkeypatch):
    starts = [np.array([e, 0, 0, 0, 0, 0]) for e in (0.02, -0.06)]
    (first,) = solve_batch(starts[:1], short_problem, cache_dir=tmp_path, progress=False)

    def no_solve(*args, **kwargs):
        raise AssertionError("load_cached solved")

    monkeypatch.setattr(short_problem, "solve", no_solve)
    files = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    got = load_cached(starts, short_problem, cache_dir=tmp_path)
    assert got[1] is None and got[0].cost == first.cost
    np.testing.assert_array_equal(got[0].excitations, first.excitations)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == files
    # another problem has other keys: nothing found
    other = OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT, effort_weight=0.02))
    assert load_cached(starts[:1], other, cache_dir=tmp_path) == [None]
    # a damaged entry is reported and left alone; a missing folder is not created
    (path,) = tmp_path.glob("*.npz")
    path.write_bytes(files[path.name][:200])
    with pytest.warns(UserWarning, match="damaged.*treated as not cached"):
        assert load_cached(starts[:1], short_problem, cache_dir=tmp_path) == [None]
    assert path.read_bytes() == files[path.name][:200]
    assert load_cached(starts, short_problem, cache_dir=tmp_path / "none") == [None, None]
    assert not (tmp_path / "none").exists()


def test_cache_key_changes_with_state_horizon_cost_and_params(short_problem):
    x = np.array([0.02, 0, 0, 0, 0, 0])
    keys = {
        cache_key(short_problem, x),
        cache_key(short_problem, x + np.array([1e-15, 0, 0, 0, 0, 0])),
        cache_key(OptimalControlProblem(cost=BenchmarkCost(horizon=0.1)), x),
        cache_key(OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT, effort_weight=0.02)), x),
        cache_key(OptimalControlProblem(params=PlantParams(mass=4.0),
                                        cost=BenchmarkCost(horizon=SHORT)), x),
    }
    assert len(keys) == 5
    assert cache_key(short_problem, x) == cache_key(
        OptimalControlProblem(cost=BenchmarkCost(horizon=SHORT)), x.copy())


def test_nmpc_predict_reports_solve_times_and_acts_like_the_bound():
    policy = NMPCPolicy(horizon=0.2)
    env = gym.make("AgonistAntagonist-v0")
    obs, info = env.reset(options={"error": 0.05})
    for _ in range(5):
        action, state = policy.predict(obs)
        assert state is None and action.shape == (2,)
        assert np.all((action >= 0) & (action <= 1))
        obs, *_ = env.step(action)
    assert len(policy.solve_times) == 5 and all(t > 0 for t in policy.solve_times)
    assert policy.failures == 0
    # Its first move is the first move of its own open-loop optimum from the same state.
    direct = policy.problem.solve(info["state"])
    policy.reset()
    first, _ = policy.predict(env.reset(options={"error": 0.05})[0])
    np.testing.assert_allclose(first, direct.excitations[0], atol=1e-4)


@pytest.mark.slow
def test_nmpc_closed_loop_reaches_the_bound():
    policy = NMPCPolicy(horizon=0.5)
    env = gym.make("AgonistAntagonist-v0")
    traj = rollout(env, policy, options={"error": 0.05})
    bound = OptimalControlProblem().solve(traj.states[0])
    assert BenchmarkCost().of_trajectory(traj) <= bound.cost * 1.01


def test_core_package_imports_without_casadi():
    code = (
        "import sys; sys.modules['casadi'] = None\n"
        "import mt_gym, mt_gym.controllers, mt_gym.cost, mt_gym.evaluation\n"
        "try:\n    import mt_gym.optimal\nexcept ImportError as e:\n    print('ERR', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "mt_gym[opt]" in out.stdout


def test_optimal_bound_script_smoke(tmp_path):
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "baselines/optimal_bound.py"
    spec = importlib.util.spec_from_file_location("optimal_bound", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("optimal_bound", module)
    spec.loader.exec_module(module)
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- optimal_bound:start -->\n<!-- optimal_bound:end -->\n")
    args = module.Args(horizon=0.2, n_starts=2, nmpc_horizon=0.05, progress=False,
                       cache_dir=str(tmp_path / "cache"), out_dir=str(tmp_path / "out"),
                       update_readme=str(doc))
    result = module.main(args)
    assert result["n_failed"] == 0
    for row in result["rows"]:
        assert row["optimal_cost"] <= row["lqr_cost"]
    assert json.loads((tmp_path / "out/optimal_bound.json").read_text())["rows"] == result["rows"]
    assert "Optimal-control bound" in (tmp_path / "doc.md").read_text()
    # Starts ±0.05 m and the paper's 0.05 m: the repeated state shares one cache entry.
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 2


# -- the bound is a best local optimum: multi-start checks ------------------------------------


def test_multistart_keeps_the_best_and_records_every_start(short_problem):
    from mt_gym.optimal import MultiStart, solve_multistart

    x0 = np.array([0.05, 0, 0, 0, 0, 0])
    starts = MultiStart(nmpc_horizon=0.05, n_random=2, seed=3)
    best = solve_multistart(short_problem, x0, starts)
    assert best.success and set(best.start_costs) == {"lqr", "zero", "nmpc", "random-0",
                                                        "random-1"}
    reached = [c for c in best.start_costs.values() if c is not None]
    assert best.cost == min(reached)
    # The LQR start is the plain solve, and every local optimum found agrees with it closely.
    assert best.start_costs["lqr"] == pytest.approx(short_problem.solve(x0).cost, rel=1e-12)
    assert (max(reached) - min(reached)) / min(reached) < 1e-6
    # Independent check of optimality: no random feasible sequence does better.
    rng = np.random.default_rng(5)
    for _ in range(20):
        U = rng.uniform(0, 1, best.excitations.shape)
        with np.errstate(all="ignore"):
            X = short_problem.rollout(x0, U)
        if np.all(np.isfinite(X)):
            assert short_problem.cost.evaluate(X, U, DT) >= best.cost
    with pytest.raises(ValueError, match="n_random"):
        MultiStart(n_random=-1)
    with pytest.raises(ValueError, match="no initial guess"):
        MultiStart(lqr=False, zero=False, nmpc_horizon=0, n_random=0)


def test_multistart_batch_is_cached_apart_from_single_solves(tmp_path, short_problem):
    from mt_gym.optimal import MultiStart, OptimalResult

    starts = MultiStart(nmpc_horizon=0.0, n_random=1)
    x = [np.array([0.02, 0, 0, 0, 0, 0])]
    assert cache_key(short_problem, x[0]) != cache_key(short_problem, x[0], starts)
    (first,) = solve_batch(x, short_problem, cache_dir=tmp_path, progress=False,
                           multistart=starts)
    (single,) = solve_batch(x, short_problem, cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert single.start_costs is None and set(first.start_costs) == {"lqr", "zero", "random-0"}
    loaded, _ = OptimalResult.load(next(p for p in tmp_path.glob("*.npz")
                                        if OptimalResult.load(p)[0].start_costs))
    assert loaded.start_costs == first.start_costs


def test_no_benchmarked_controller_scores_below_the_bound(tmp_path):
    """Every controller row of the committed benchmark against the committed J* per case, and
    J* against its cached solve (copied, so that nothing under results/ is written)."""
    import csv
    import shutil
    from pathlib import Path

    from mt_gym.benchmark.cases import benchmark_cases

    root = Path(__file__).resolve().parents[1] / "results/benchmark"
    with open(root / "benchmark.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    bound = {r["case"]: float(r["J"]) for r in rows if r["family"] == "optimal"}
    cases = benchmark_cases()
    assert set(bound) == {c.name for c in cases}
    checked = 0
    for r in rows:
        if r["family"] != "optimal" and r["status"] == "ok":
            assert float(r["J"]) >= bound[r["case"]] * (1 - 1e-9), (r["controller"], r["case"])
            checked += 1
    assert checked >= 3 * len(cases)
    cache = tmp_path / "cache"
    shutil.copytree(root / "optimal_cache", cache)
    results = solve_batch([c.state for c in cases], OptimalControlProblem(), cache_dir=cache,
                          progress=False)
    for case, res in zip(cases, results, strict=True):
        assert res.success and res.cost == pytest.approx(bound[case.name], rel=1e-9)
