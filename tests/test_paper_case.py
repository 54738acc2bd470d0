"""The paper's case side by side (``mt-gym demo``): the same numbers as the committed benchmark,
J* read from the committed cache without solving or writing, a missing J* reported, and the
animation's panels and frames."""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mt_gym.benchmark.paper_case import paper_case, paper_case_rows, paper_case_runs, paper_case_table
from mt_gym.evaluation import Trajectory

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "results" / "benchmark" / "optimal_cache"


def _committed_paper_rows() -> dict[str, dict[str, str]]:
    with (ROOT / "results" / "benchmark" / "benchmark.csv").open() as f:
        return {r["controller"]: r for r in csv.DictReader(f) if r["case"] == "paper"}


def test_paper_case_is_the_benchmarks_first_case():
    np.testing.assert_array_equal(paper_case().state, [0.05, 0, 0, 0, 0, 0])
    assert paper_case().name == "paper"


@pytest.mark.committed
def test_paper_case_scores_as_the_committed_benchmark_and_only_reads_the_cache():
    pytest.importorskip("casadi")
    before = sorted((p.name, p.stat().st_mtime_ns) for p in CACHE.iterdir())
    runs = paper_case_runs(optimal_cache=CACHE, controllers=("pd-1ms", "pd-p26-1ms", "lqr"))
    assert sorted((p.name, p.stat().st_mtime_ns) for p in CACHE.iterdir()) == before
    committed = _committed_paper_rows()
    rows = {r["name"]: r for r in paper_case_rows(runs)}
    assert list(rows) == ["pd-1ms", "pd-p26-1ms", "lqr", "optimal"]
    for name, row in rows.items():
        ref = committed[name]
        assert row["J"] == pytest.approx(float(ref["J"]), rel=1e-6), name
        assert row["settling_time"] == pytest.approx(float(ref["settling_time"])), name
        assert row["success"] == (float(ref["success"]) == 1.0), name
        assert row["ratio"] == pytest.approx(float(ref["J"]) / float(committed["optimal"]["J"]),
                                             rel=1e-6)
        # the error at the end of the trajectory, independently of the metrics module
        traj = next(r for r in runs if r.name == name).trajectories["paper"]
        assert row["final_error"] == abs(traj.states[-1, 0])
        assert row["success"] <= (row["final_error"] < 1e-3)
    assert rows["optimal"]["ratio"] == 1.0 and min(r["ratio"] for r in rows.values()) >= 1.0


def test_missing_jstar_is_reported_and_nothing_is_written(tmp_path):
    cache = tmp_path / "cache"
    no_casadi = importlib.util.find_spec("casadi") is None
    with pytest.warns(UserWarning, match="optimal") if no_casadi else contextlib.nullcontext():
        runs = paper_case_runs(optimal_cache=cache, controllers=("lqr",))
    rows = paper_case_rows(runs)
    assert [r["status"] for r in rows] == ["ok", "missing"]
    assert math.isnan(rows[0]["ratio"]) and math.isnan(rows[1]["J"])
    assert not cache.exists()
    table = paper_case_table(runs).splitlines()
    assert len(table) == 4 and table[1].startswith("|--")
    assert table[3].split("|")[1].strip() == "optimal (missing)"
    assert len({len(line) for line in table}) == 1  # aligned


def test_unknown_reference_is_refused_by_name():
    with pytest.raises(ValueError, match="controllers: \\['pid'\\]"):
        paper_case_runs(controllers=("pid",))


def _trajectory(dt: float, n: int, terminated: bool = False) -> Trajectory:
    t = dt * np.arange(n + 1)
    states = np.zeros((n + 1, 6))
    states[:, 0] = 0.05 * np.exp(-t)
    return Trajectory(t, states, np.full((n, 2), 0.5), np.zeros(n), terminated, not terminated)


def test_animation_has_a_panel_per_trajectory_and_a_frame_per_step(tmp_path):
    pytest.importorskip("pygame")
    from PIL import Image

    from mt_gym.benchmark.animation import animate_trajectories

    trajs = {"fine": _trajectory(0.001, 500), "coarse": _trajectory(0.01, 30, terminated=True),
             "short": _trajectory(0.01, 10)}
    path = tmp_path / "a.gif"
    n = animate_trajectories(trajs, path, frame_dt=0.05, slowdown=2.0, hold=1.0)
    assert n == 11  # 0, 0.05, ..., 0.5 s: the longest episode, "fine"
    with Image.open(path) as gif:
        assert gif.size == (600, 3 * 200) and gif.n_frames == n
        assert gif.info["duration"] == 100  # 50 ms played twice as slowly
        gif.seek(n - 1)
        assert gif.info["duration"] == 1000
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]  # written atomically
    with pytest.raises(ValueError, match="frame_dt"):
        animate_trajectories(trajs, path, frame_dt=0.0)
