"""``baselines/select_pilots.py``: pilots scored on the selection set, with the bound solved there."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("casadi")

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("select_pilots", ROOT / "baselines/select_pilots.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("select_pilots", module)
    spec.loader.exec_module(module)
    return module


def test_select_pilots_smoke(tmp_path):
    """The selection set's 14 rest starts: the LQR's median ``J`` is not below the bound, a
    single seed's family median is its own, the tracking LQR holds the sine within 1 mm, the
    predictor holds every start under a delay, and the files say what the call returned."""
    from mt_gym.benchmark.cases import selection_cases

    module = _script()
    # the committed solutions of the selection set hold these 14 (nothing is solved again)
    cache = tmp_path / "cache"
    shutil.copytree(ROOT / "results/selection/optimal_cache", cache)
    solved = set(cache.iterdir())
    args = module.Args(agents_dir=str(ROOT / "agents"), algos=("ppo",), seeds=("31",), n_random=0,
                       out_dir=str(tmp_path / "out"), optimal_cache=str(tmp_path / "cache"),
                       conditions=("delay",))
    result = module.main(args)
    assert result["n_cases"] == len(selection_cases(0)) == 14 and result["optimal_solved"] == 14
    assert set(cache.iterdir()) == solved
    rows = {r["controller"]: r for r in result["regulation"]}
    assert set(rows) == {"lqr", "ppo-residual-track-31"}
    assert rows["lqr"]["ratio_median"] >= 1.0
    assert result["families"]["ppo-residual-track"] == rows["ppo-residual-track-31"]["ratio_median"]
    track = {r["controller"]: r for r in result["tracking"]}
    assert set(track) == {"lqr-track", "lqr-track-accel", "lqr-track-jerk", "lqr-track-act",
                          "ppo-residual-track-31"}
    assert track["lqr-track"]["success"] == 1.0 and track["lqr-track"]["rms_worst_mm"] < 1.0
    assert track["lqr-track-accel"]["rms_worst_mm"] < track["lqr-track"]["rms_worst_mm"]
    assert track["lqr-track-jerk"]["rms_worst_mm"] < track["lqr-track-accel"]["rms_worst_mm"]
    assert track["lqr-track-act"]["rms_worst_mm"] < track["lqr-track-jerk"]["rms_worst_mm"]
    saved = json.loads((tmp_path / "out/selection.json").read_text())
    assert saved["regulation"] == result["regulation"]
    assert saved["agents_dir"] == "agents"  # the record names no folder of this machine
    assert "| ppo-residual-track-31 | ppo-residual-track |" in (tmp_path / "out/selection.md").read_text()
    assert np.isfinite([r["ratio_worst"] for r in result["regulation"]]).all()
    # under one period of delay the predictor over one period holds every start (it replays
    # the delayed period through the design plant's exact step)
    delay = {r["controller"]: r["success"]["delay"] for r in result["conditions"]}
    assert set(delay) == {"lqr", "lqr-predict-1", "lqr-track", "ppo-residual-track-31"}
    assert delay["lqr-predict-1"] == 1.0


def test_select_pilots_without_conditions_adds_no_table():
    module = _script()
    assert module._conditions((), [], None, []) == []
    result = {"n_cases": 0, "optimal_solved": 0, "regulation": [], "families": {},
              "tracking": [], "conditions": []}
    assert "success under" not in module._markdown(result)


def test_select_pilots_refuses_an_unknown_condition():
    module = _script()
    with pytest.raises(ValueError, match=r"conditions: \['fog'\] are not among"):
        module.Args(conditions=("delay", "fog"))


def test_select_pilots_refuses_a_folder_without_agents(tmp_path):
    module = _script()
    with pytest.raises(SystemExit, match="agents_dir: no ppo agent"):
        module.main(module.Args(agents_dir=str(tmp_path), algos=("ppo",),
                                out_dir=str(tmp_path / "out")))
