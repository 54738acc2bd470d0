"""Every generated file under ``results/`` is what its command writes today.

Each test runs the command's fast part (one design, a few cases) and compares it with the
committed numbers, bit for bit, or renders the committed report again from the committed data it
was written from and compares the text. Figures (PNG, GIF) are not compared: their bytes depend
on matplotlib's and FreeType's versions; the data they plot is. Timings (``speed.json``, the
wall times a report states) are measurements of the machine that made them: they are compared
only as the report renders them from its own record.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"

pytestmark = pytest.mark.committed


def _script(name: str):
    """A script of ``baselines/`` as a module."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "baselines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _json(path: Path):
    return json.loads(path.read_text())


def test_multistart_report_joins_its_solves_with_todays_benchmark():
    """multistart.md from multistart.json and the committed benchmark.csv (what
    ``optimal_multistart.py --report-only`` writes), and its best controller per case is the
    lowest J of that case in benchmark.csv."""
    ms = _script("optimal_multistart")
    result = _json(RESULTS / "benchmark" / "multistart.json")
    costs = ms._controller_costs(str(RESULTS / "benchmark" / "benchmark.csv"))
    text = ms.markdown(result, costs)
    assert text == (RESULTS / "benchmark" / "multistart.md").read_text()
    with open(RESULTS / "benchmark" / "benchmark.csv", newline="") as f:
        paper = [r for r in csv.DictReader(f)
                 if r["case"] == "paper" and r["family"] != "optimal" and r["status"] == "ok"]
    best = min(paper, key=lambda r: float(r["J"]))
    assert "| paper | " in text and f"| {best['controller']} |" in text.split("| paper |")[1].split("\n")[0]


def test_lqr_weight_search_row_of_the_chosen_design_reproduces():
    """tune_lqr.json's chosen design, searched again alone (the fast part of the command: one
    weight pair instead of the grid), gives the committed row bit for bit, and tune_lqr.md is
    its report."""
    tune = _script("tune_lqr")
    committed = _json(RESULTS / "lqr" / "tune_lqr.json")
    best = committed["best"]
    args = tune.parse_args([])
    args.velocity_weights = (best["velocity_weight"],)
    args.effort_weights = (best["effort_weight"],)
    args.out_dir = ""
    args.update_readme = ""
    row = tune.search_rows(args)[0]
    assert row == best
    assert tune.markdown(committed) == (RESULTS / "lqr" / "tune_lqr.md").read_text()


def test_optimal_bound_report_is_its_record():
    bound = _script("optimal_bound")
    committed = _json(RESULTS / "lqr" / "optimal_bound.json")
    assert bound.markdown(committed) == (RESULTS / "lqr" / "optimal_bound.md").read_text()


def test_selection_report_is_its_record():
    select = _script("select_pilots")
    committed = _json(RESULTS / "selection" / "selection.json")
    assert select._markdown(committed) == (RESULTS / "selection" / "selection.md").read_text()


def test_certify_report_is_its_summary(tmp_path):
    """``mt-gym certify --report-only`` on the committed summary writes the committed table,
    and the summary back unchanged."""
    from mt_gym.benchmark.certify.report import rewrite_report

    shutil.copy(RESULTS / "certify" / "summary.json", tmp_path / "summary.json")
    rewrite_report(tmp_path)
    for name in ("certify.md", "summary.json"):
        assert (tmp_path / name).read_text() == (RESULTS / "certify" / name).read_text(), name


def test_certify_lqr_row_reproduces():
    """The switched LQR's certificate, computed again, is its committed row: its structure and
    verdict exactly, the equilibrium and spectral radii to LAPACK's round-off, and the numbers
    that come from the Lyapunov matrix, which an SDP solver computes through the CPU's BLAS,
    to five times their largest spread across this machine's OpenBLAS core types (Haswell,
    Prescott, Core2, Nehalem, Sandybridge; ``OPENBLAS_CORETYPE=... mt-gym certify
    --agents-dir '' --controllers lqr``: the level 2.1e-3 relative, the region's radii 1.06e-3,
    the count of sampled states 9.6e-4, the certified decay rate 1.11e-5)."""
    from mt_gym.benchmark.certify import CertifyConfig, certify_controllers
    from mt_gym.benchmark.certify.run import _row

    summary = _json(RESULTS / "certify" / "summary.json")
    committed = next(r for r in summary["controllers"] if r["name"] == "lqr")
    config = CertifyConfig(agents_dir="", progress=False, controllers=("lqr",))
    (name, family, cert, seconds), = certify_controllers(config, {})
    row = _row(name, family, cert, seconds, None)
    for key in ("certified", "stable", "structure"):
        assert row[key] == committed[key], key
    for key, rel in (("equilibrium", 1e-9), ("spectral_radii", 1e-12),
                     ("region_level", 1.1e-2), ("rest_radius_m", 5.3e-3), ("max_error_m", 5.3e-3),
                     ("n_evaluated", 4.8e-3), ("decay_rate_per_s", 5.6e-5)):
        assert row[key] == pytest.approx(committed[key], rel=rel, abs=1e-15), key


def test_speed_report_is_its_record():
    from mt_gym.speed import render_markdown

    record = _json(RESULTS / "speed" / "speed.json")
    assert render_markdown(record) == (RESULTS / "speed" / "speed.md").read_text()


def test_benchmark_rows_of_the_analytic_controllers_reproduce():
    """The benchmark's PD, LQR and tracking-free rows on its first cases, run again, are the
    committed rows of benchmark.csv bit for bit."""
    from mt_gym.benchmark import run_policy
    from mt_gym.benchmark.cases import benchmark_cases
    from mt_gym.controllers import SwitchedLQR, SwitchedTanhPD
    from mt_gym.cost import BenchmarkCost

    with open(RESULTS / "benchmark" / "benchmark.csv", newline="") as f:
        committed = {(r["controller"], r["case"]): r for r in csv.DictReader(f)}
    cases = benchmark_cases()[:4]
    for name, policy in (("lqr", SwitchedLQR()), ("pd-1ms", SwitchedTanhPD())):
        run = run_policy(name, name, policy, policy.control_dt, cases, BenchmarkCost())
        for case, row in zip(cases, run.rows, strict=True):
            ref = committed[(name, case.name)]
            assert row["J"] == float(ref["J"]), (name, case.name)
            assert float(row["success"]) == float(ref["success"]), (name, case.name)
    assert np.isfinite(float(committed[("lqr", "paper")]["J"]))


def _runs_from_csv(path: Path):
    """The benchmark's runs as its CSV records them (one ``ControllerRun`` per controller)."""
    from mt_gym.benchmark.episodes import ControllerRun
    from mt_gym.benchmark.metrics import METRIC_NAMES

    runs: dict[str, ControllerRun] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            run = runs.setdefault(r["controller"], ControllerRun(
                r["controller"], r["family"], int(r["seed"]) if r["seed"] else None))
            row = {"case": r["case"], "status": r["status"], "control_dt": float(r["control_dt"]),
                   "terminated": None if r["terminated"] == "" else bool(int(r["terminated"]))}
            row.update({m: float(r[m]) for m in METRIC_NAMES})
            run.rows.append(row)
    return list(runs.values())


def _without_times(value):
    """``value`` with every wall time left out (a measurement of the machine)."""
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items()
                if "wall" not in k and "time_s" not in k}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def test_benchmark_summary_is_the_statistics_of_its_csv():
    """summary.json's per-run and per-family statistics are those of benchmark.csv's rows,
    computed again (``mt_gym.benchmark.report.summarise``); wall times excepted."""
    from mt_gym.benchmark.report import summarise
    from mt_gym.benchmark.tables import json_safe

    committed = _json(RESULTS / "benchmark" / "summary.json")
    runs = _runs_from_csv(RESULTS / "benchmark" / "benchmark.csv")
    again = json.loads(json.dumps(json_safe(summarise(runs))))
    assert _without_times(again["runs"]) == _without_times(committed["runs"])
    assert _without_times(again["families"]) == _without_times(committed["families"])
    assert again["bound_cases"] == committed["bound_cases"]


def test_jax_trained_controller_scores_as_its_summary(tmp_path):
    """The committed BPTT controller (results/jax/bptt), scored again in numpy on the 60 cases
    (``jax_bptt.py --rescore``: no training), has its summary's success and J bit for bit. The
    training itself is a record (XLA compiles for the CPU it runs on)."""
    pytest.importorskip("jax")
    import shutil

    folder = tmp_path / "bptt"
    folder.mkdir()
    committed = _json(RESULTS / "jax" / "bptt" / "summary.json")
    first = {k: v for k, v in committed["rows"][0].items() if k != "selection"}
    shutil.copy(RESULTS / "jax" / "bptt" / f"jax-bptt_{first['seed']}.npz", folder)
    # one seed, its benchmark score only (a row without "selection" is rescored without it)
    (folder / "summary.json").write_text(json.dumps({**committed, "rows": [first]}))
    again = _script("jax_bptt").main(["--rescore", "--out-dir", str(folder)])["rows"][0]
    for key in ("cases", "success", "mean_J", "median_J_over_Jstar", "worst_J_over_Jstar"):
        assert again[key] == first[key], key


def test_benchmark_rows_of_the_exported_policies_reproduce():
    """The exported policies' rows of benchmark.csv (``--policies``: results/jax,
    results/imitation), scored again on the first cases, bit for bit; over the 60 cases their
    success and mean J are those the training scripts recorded in their summary.json."""
    from mt_gym.benchmark.cases import benchmark_cases
    from mt_gym.benchmark.episodes import run_agent
    from mt_gym.benchmark.exported import COMMITTED_POLICIES, EXPORTED_FAMILIES, load_policies
    from mt_gym.cost import BenchmarkCost

    with open(RESULTS / "benchmark" / "benchmark.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["family"] in EXPORTED_FAMILIES]
    policies = load_policies(tuple(str(ROOT / p) for p in COMMITTED_POLICIES))
    assert sorted({r["controller"] for r in rows}) == sorted(p.name for p in policies)
    committed = {(r["controller"], r["case"]): r for r in rows}
    cases = benchmark_cases()[:3]
    families = {p.config["algo"]: p for p in policies}
    for policy in families.values():  # the last seed of each family
        run = run_agent(policy, cases, BenchmarkCost())
        for case, row in zip(cases, run.rows, strict=True):
            ref = committed[(policy.name, case.name)]
            assert row["J"] == float(ref["J"]), (policy.name, case.name)
            assert float(row["success"]) == float(ref["success"]), (policy.name, case.name)
    recorded = {f"{summary.get('family', 'jax-ppo')}-{r['seed']}": r
                for summary in (_json(RESULTS / folder / "summary.json")
                                for folder in ("jax/ppo", "jax/ppo_residual", "jax/bptt",
                                               "imitation/bc", "imitation/dagger"))
                for r in summary["rows"]}
    assert sorted(recorded) == sorted(p.name for p in policies)
    for name, record in recorded.items():
        mine = [r for r in rows if r["controller"] == name]
        assert len(mine) == record["cases"] == 60, name
        assert float(np.mean([float(r["J"]) for r in mine])) == record["mean_J"], name
        assert float(np.mean([float(r["success"]) for r in mine])) == record["success"], name
