import importlib.util
import json

import pytest

pytest.importorskip("stable_baselines3")

from mt_gym.cli.bench_env import main  # noqa: E402
from mt_gym.speed import JAX_ROW, NOISE_ROW, ONE_VARIANT, PLAIN_ROW  # noqa: E402


def test_quick_bench_env_writes_a_well_formed_report(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- speed:start -->\nold\n<!-- speed:end -->\noutro\n")
    assert main(["--quick", "--out-dir", str(tmp_path / "speed"), "--update-readme", str(readme)]) == 0
    results = json.loads((tmp_path / "speed" / "speed.json").read_text())
    single = results["single"]
    assert set(single) == {"AgonistAntagonist-v0", "Pendulum-v1", "CartPole-v1"}
    for name in ("Pendulum-v1", "CartPole-v1"):
        row = single[name]
        assert len(row["repeats"]) == 2 and row["median_steps_per_s"] > 0
        ours = single["AgonistAntagonist-v0"]["repeats"]
        ratios = sorted(a / b for a, b in zip(ours, row["repeats"], strict=True))
        assert row["ours_over_this"] == pytest.approx(sum(ratios) / 2)  # median of two
    assert set(results["vector"]) == {"1", "64"}
    assert "SyncVectorEnv(AgonistAntagonist-v0)" in results["vector"]["64"]
    assert set(results["training"]["4"]) == {"PPO on SB3VecEnv (native)", "PPO on DummyVecEnv"}
    variants = results["variants"]["64"]
    alone = {f"AgonistAntagonist-v0 native, only {key}" for key in ONE_VARIANT}
    assert alone | {NOISE_ROW} <= set(variants)
    plain = variants[PLAIN_ROW]["median_steps_per_s"]
    bound = 1 / (1 + plain / variants[NOISE_ROW]["median_steps_per_s"])
    md = (tmp_path / "speed" / "speed.md").read_text()
    assert "CartPoleVectorEnv" in md and "Pendulum-v1" in md
    assert f"reaches at most {bound:.2f} of the plain env's rate" in md
    text = readme.read_text()
    assert "old" not in text and md.strip() in text and text.endswith("outro\n")
    if importlib.util.find_spec("jax") is None:
        assert results["jax_compile_s"].startswith("skipped")
    else:  # the JAX env beside the native one in the large-batch table (N = 2048 when quick)
        row = results["large"]["2048"][JAX_ROW]
        assert row["median_steps_per_s"] > 0 and row["ours_over_this"] > 0
        assert results["jax_compile_s"]["2048"] > 0
        assert "The JAX env's compilation, not in its rate" in md


def test_the_threaded_env_is_compared_with_cartpole_repeat_by_repeat():
    from mt_gym.speed import THREADS_ROW, _threads_over_cartpole

    vector = {"64": {"CartPoleVectorEnv": {"repeats": [1.0, 2.0]}},
              "4096": {"CartPoleVectorEnv": {"repeats": [10.0, 20.0, 40.0]},
                       THREADS_ROW: {"repeats": [30.0, 50.0, 60.0]}}}
    lines = _threads_over_cartpole(vector)
    assert lines == ["", "At N = 4096 the native env with 2 threads (helper threads of the "
                     "compiled loop; `CartPoleVectorEnv` has none) runs 2.50 (1.50–3.00) times "
                     "as many env-steps/s as `CartPoleVectorEnv`."]


def test_the_thread_split_compares_each_threads_time_per_column_with_one_thread():
    from mt_gym.speed import _thread_split

    # one thread: 1000 ns a column; two: the helper ran 40 % of the columns at 2000 ns each,
    # the caller 60 % at 1500 ns; a split without helper columns says nothing
    split = {"rows": ["two", "one"], "one": {"caller_columns": 100, "caller_ns": 100_000},
             "two": {"caller_columns": 60, "caller_ns": 90_000, "helper_columns": 40,
                     "helper_ns": 80_000}}
    idle = {"rows": ["two", "one"], "one": split["one"],
            "two": {"caller_columns": 100, "caller_ns": 1, "helper_columns": 0, "helper_ns": 0}}
    lines = _thread_split({"4096": split, "64": idle})
    assert len(lines) == 2 and lines[1].startswith(
        "At N = 4096, in the runs of `two` the helper thread ran 40 % of the columns, and a "
        "column took 1.50 (calling thread) and 2.00 (helper) times as long as in `one`")
