"""The measurement scripts behind the closing notes' figures run, and say what they measure:
``baselines/tracking_error_sources.py`` (the trackers' error, in the order their designs
predict), ``baselines/profile_variants.py`` and ``baselines/bench_kernel_flags.py`` (small sizes;
no timing is asserted)."""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "baselines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


def test_tracking_error_sources_in_the_order_of_what_each_design_is_told(capsys):
    module = _script("tracking_error_sources")
    out = module.main(module.Args(cases=2))
    # each design told more of the sine tracks closer; the compensated one closest
    assert out["accel"] > out["accel, exact acceleration"] > out["sine exosystem"]
    assert out["accel, three rates"] == pytest.approx(out["accel, exact acceleration"], rel=0.05)
    assert out["jerk"] == pytest.approx(out["sine exosystem"], rel=0.05)
    assert out["jerk, activation compensated"] < out["jerk"] / 20
    assert 0 <= out["compensated lower on"] <= 60
    assert "regulation, 60 benchmark cases" in capsys.readouterr().out


def test_profile_variants_runs(capsys):
    module = _script("profile_variants")
    out = module.main(module.Args(num_envs=64, steps=3, top=3))
    assert out["ns_per_column"] > 0 and out["resets_per_step"] >= 0
    assert "the variant batch's resets" in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_bench_kernel_flags_builds_and_runs_both_flag_sets(capsys):
    pytest.importorskip("mt_gym.plant._kernel")
    module = _script("bench_kernel_flags")
    assert "-ffp-contract=off" in module.kernel_flags()  # read from setup.py
    rates = module.main(module.Args(num_envs=256, repeats=5, rounds=1))
    assert set(rates) == {"kernel flags", "-march=native -ffast-math"}
    assert all(r["plant"][0] > 0 and r["task"][0] > 0 for r in rates.values())
    assert "M columns/s" in capsys.readouterr().out


def test_jax_bench_env_measures_both_envs(tmp_path, capsys):
    pytest.importorskip("jax")
    module = _script("jax_bench_env")
    rows = module.main(["--sizes", "64", "--steps", "5", "--repeats", "1",
                        "--key-impl", "threefry2x32", "--out-dir", str(tmp_path)])
    assert rows[0]["jax_steps_per_s"] > 0 and rows[0]["native_steps_per_s"] > 0
    assert (tmp_path / "jax_bench_env.json").is_file()
    assert "JAX env-steps/s" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize(("name", "argv"), [
    ("jax_ppo", ["--timesteps", "2048", "--num-envs", "8", "--num-steps", "32", "--epochs", "1",
                 "--minibatches", "2", "--seeds", "2", "--max-cases", "2"]),
    ("jax_bptt", ["--iterations", "2", "--batch", "4", "--max-cases", "2"]),
])
def test_jax_training_scripts_train_export_and_score(name, argv, tmp_path):
    pytest.importorskip("jax")
    pytest.importorskip("optax")
    module = _script(name)
    summary = module.main([*argv, "--out-dir", str(tmp_path)])
    rows = summary["rows"]
    assert all(r["cases"] == 2 and 0 <= r["success"] <= 1 for r in rows)
    assert rows[0]["median_J_over_Jstar"] >= 1.0  # J* (the committed bound) is never beaten
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".json"] + [".npz"] * len(rows)


def test_imitation_script_clones_continues_with_dagger_and_scores(tmp_path):
    pytest.importorskip("casadi")
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("minari")
    module = _script("imitation")
    summaries = module.main(["--starts", "2", "--iterations", "1", "--episodes", "1",
                             "--epochs", "1", "--refit-epochs", "1", "--max-cases", "1",
                             "--minari-dir", str(tmp_path / "minari"),
                             "--out-dir", str(tmp_path / "out")])
    bc, dagger = summaries["bc"]["rows"][0], summaries["dagger"]["rows"][0]
    assert (bc["round"], dagger["round"]) == (0, 1) and dagger["pairs"] > bc["pairs"]
    assert bc["cases"] == 1 and bc["selection"]["cases"] == 64
    out = tmp_path / "out"
    assert sorted(p.name for p in (out / "dagger").iterdir()) == \
        ["dagger_0.npz", "dagger_0.zip", "summary.json"]
    assert (out / "bc" / "bc_0.npz").is_file() and any((tmp_path / "minari").rglob("*.hdf5"))
    with pytest.raises(SystemExit):  # a second run into the same folder is refused
        module.main(["--out-dir", str(out)])
