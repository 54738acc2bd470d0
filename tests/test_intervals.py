"""The statistics over seeds (mt_gym.benchmark.intervals) against scipy's independent ones, and
the committed intervals as the output of their command's function on the committed csv."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import mannwhitneyu, trim_mean

from mt_gym.benchmark import intervals as iv

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(7)


@pytest.mark.parametrize("shape", [(3, 60), (10, 7), (1, 5), (4, 4)])
def test_iqm_is_scipys_quarter_trimmed_mean(shape):
    x = RNG.lognormal(0.0, 1.0, shape)
    assert iv.iqm(x) == pytest.approx(trim_mean(x, 0.25, axis=None), rel=1e-14)


def test_improvement_is_the_mean_mann_whitney_statistic_over_tasks():
    x = RNG.integers(0, 5, (3, 40)).astype(float)  # small integers: many ties
    y = RNG.integers(0, 5, (2, 40)).astype(float)
    # U of (y, x) counts the pairs with y > x, i.e. x better (lower), ties half
    expected = np.mean([mannwhitneyu(y[:, j], x[:, j]).statistic / (3 * 2) for j in range(40)])
    assert iv.improvement(x, y) == pytest.approx(expected, rel=1e-14)
    assert iv.improvement(x, x) == pytest.approx(0.5)


def test_intervals_hold_their_point_and_collapse_for_one_run_or_equal_runs():
    ratio = 1.0 + RNG.exponential(0.1, (3, 30))
    m = {"lqr": {"ratio": 1.2 + 0 * ratio[:1], "success": np.ones((1, 30))},
         "fam": {"ratio": ratio, "success": (ratio < 1.2).astype(float)},
         "same": {"ratio": np.repeat(ratio[:1], 3, axis=0), "success": np.ones((3, 30))}}
    e = iv.interval_estimates(m)["families"]
    point, lo, hi = e["fam"]["ratio_iqm"]
    assert lo <= point <= hi and lo < hi
    assert e["lqr"]["ratio_iqm"] == [pytest.approx(1.2)] * 3  # one run: no spread to resample
    assert len(set(e["same"]["ratio_iqm"])) == 1  # equal runs: every resample is the same
    p, lo, hi = e["fam"]["improvement_over_lqr"]
    assert lo <= p <= hi and p == pytest.approx(np.mean(ratio < 1.2))
    prof, lo, hi = (np.asarray(v) for v in e["fam"]["profile"])
    assert np.all(np.diff(prof) >= 0) and np.all(lo <= prof) and np.all(prof <= hi)
    assert iv.interval_estimates(m) == iv.interval_estimates(m)  # seeded


@pytest.mark.committed
def test_committed_intervals_are_the_statistics_of_the_committed_csv(tmp_path):
    from mt_gym.benchmark.report import write_intervals

    out = ROOT / "results" / "benchmark"
    write_intervals((out / "benchmark.csv").read_text(), tmp_path)
    for name in ("intervals.md", "intervals.json"):
        assert (tmp_path / name).read_text() == (out / name).read_text(), name
    families = json.loads((out / "intervals.json").read_text())["families"]
    rows = list(csv.DictReader((out / "benchmark.csv").open()))
    seeds = {r["seed"] for r in rows if r["family"] == "ppo-residual-track"}
    assert families["ppo-residual-track"]["n_runs"] == len(seeds)
