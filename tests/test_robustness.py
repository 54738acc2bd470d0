"""Robustness benchmark: the condition table builds valid envs that really change the task, a
quick end-to-end run writes well-formed outputs, ``--resume`` skips finished work, and noisy
episodes reproduce from their seeds whatever the order."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import mt_gym  # noqa: F401
from mt_gym import variants
from mt_gym.benchmark import robustness
from mt_gym.benchmark.cases import benchmark_cases
from mt_gym.benchmark.episodes import make_scoring_env, run_policy
from mt_gym.benchmark.metrics import METRIC_NAMES
from mt_gym.benchmark.robustness import conditions as rc
from mt_gym.benchmark.robustness import report as rr
from mt_gym.benchmark.robustness import run as rb
from mt_gym.benchmark.robustness.config import Result, RobustnessConfig
from mt_gym.controllers import SwitchedLQR
from mt_gym.cost import BenchmarkCost
from mt_gym.ids import RANDOMIZED_ENV_ID

from .conftest import judgements, over_shipped_agents

ROOT = Path(__file__).resolve().parents[1]


def _env(name: str, control_dt: float = 0.01):
    env = make_scoring_env(control_dt, 3.0, env_kwargs=rc.CONDITIONS[name].env_kwargs)
    return rc.base_observation(env)


# -- the condition table -------------------------------------------------------------------------

def test_condition_table_builds_valid_envs_for_every_case():
    assert rc.CONDITION_NAMES[0] == "nominal" and len(rc.CONDITION_NAMES) >= 9
    cases = benchmark_cases()
    namespace = vars(variants)
    for name, cond in rc.CONDITIONS.items():
        assert f"``{name}``" in robustness.__doc__  # documented in the module's table
        # the tables' source text is the condition itself
        text = cond.kwargs_text()
        assert eval(f"dict({'' if text == '{}' else text})", namespace) == cond.env_kwargs  # noqa: S307
        env = _env(name)
        assert env.observation_space.shape == (6,)
        assert env.unwrapped.max_episode_steps == 300
        for k, case in enumerate(cases):
            obs, info = env.reset(seed=k, options={"state": case.state})
            assert obs.shape == (6,) and env.observation_space.contains(obs)
            np.testing.assert_array_equal(info["state"], case.state)
        env.close()


def test_conditions_change_the_plant_and_tracking_keeps_six_observations():
    nominal = mt_gym.PlantParams()
    env = _env("mass-x2")
    env.reset(seed=0, options={"error": 0.05})
    assert env.unwrapped.plant_params.mass == 7.6 and env.unwrapped.params.mass == 3.8
    env = _env("f0m1-x0.5")
    env.reset(seed=0, options={"error": 0.05})
    p = env.unwrapped.plant_params
    assert p.muscle1.max_isometric_force == 0.5 * nominal.muscle1.max_isometric_force
    assert p.muscle2.max_isometric_force == nominal.muscle2.max_isometric_force
    env = _env("tau-x1.5")
    env.reset(seed=0, options={"error": 0.05})
    p = env.unwrapped.plant_params
    assert p.muscle2.activation_time == pytest.approx(1.5 * nominal.muscle2.activation_time)
    assert p.muscle1.deactivation_time == pytest.approx(1.5 * nominal.muscle1.deactivation_time)
    raw = make_scoring_env(0.01, 3.0, env_kwargs=rc.CONDITIONS["tracking"].env_kwargs)
    assert raw.observation_space.shape == (8,)
    wrapped = rc.base_observation(raw)
    assert isinstance(wrapped, rc.BaseObservation) and wrapped.observation_space.shape == (6,)
    np.testing.assert_array_equal(wrapped.observation_space.high, raw.observation_space.high[:6])
    obs, info = wrapped.reset(seed=0, options={"state": np.zeros(6)})
    for _ in range(50):
        obs, _, terminated, _, info = wrapped.step(np.zeros(2, np.float32))
    assert obs.shape == (6,) and not terminated
    # at rest on the fixed target, the error is the reference's offset: 0.02 sin(π/2 · 0.5 s)
    assert info["state"][0] == pytest.approx(0.02 * math.sin(math.pi / 4), rel=1e-9)
    assert obs[0] == pytest.approx(info["state"][0] / raw.unwrapped.obs_scale[0], rel=1e-5)
    assert rc.base_observation(_env("nominal").unwrapped).observation_space.shape == (6,)


def test_combined_conditions_apply_both_and_refuse_what_cannot_combine():
    combined = rc.condition("tracking+f0m1-x0.5")
    assert combined.env_kwargs == {**rc.CONDITIONS["tracking"].env_kwargs,
                                   **rc.CONDITIONS["f0m1-x0.5"].env_kwargs}
    assert combined.description == "tracking 0.02 sin(π t / 2) m; F0M x 0.5, muscle 1"
    assert rc.condition("tracking") is rc.CONDITIONS["tracking"]
    env = make_scoring_env(0.01, 3.0, env_kwargs=combined.env_kwargs)
    env.reset(seed=0, options={"error": 0.05})
    nominal = mt_gym.PlantParams()
    assert env.observation_space.shape == (8,)  # the reference's entries
    assert env.unwrapped.plant_params.muscle1.max_isometric_force == \
        0.5 * nominal.muscle1.max_isometric_force
    sensor = rc.condition("tracking+delay+noise").env_kwargs
    assert sensor["observation_delay"] == 1 and sensor["observation_noise"] == 0.003
    for name, match in (("mass-x2+f0m1-x0.5", r"sets \['randomization'\] twice"),
                        ("tracking+tracking", r"sets \['reference'\] twice"),
                        ("nominal+tracking", "names no condition"),
                        ("tracking+bogus", "names no condition"), ("bogus", "names no condition")):
        with pytest.raises(ValueError, match=match):
            rc.condition(name)
    with pytest.raises(ValueError, match="conditions: 'tau-x1.5\\+mass-x2'"):
        RobustnessConfig(conditions=("tau-x1.5+mass-x2",))


# -- end to end ----------------------------------------------------------------------------------

def _readme(tmp_path: Path) -> Path:
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- robustness:start -->\nSTALE-BLOCK\n<!-- robustness:end -->\n\n## After\n")
    return readme


def test_quick_mode_writes_well_formed_outputs(tmp_path, capsys):
    from mt_gym.cli import main

    out, readme = tmp_path / "robust", _readme(tmp_path)
    assert main(["robustness", "--agents-dir", "", "--conditions", "noise", "nominal",
                 "--max-cases", "2", "--out-dir", str(out), "--update-readme", str(readme),
                 "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["n_results"] == 18
    with open(out / "robustness.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 9 * 2 * 2  # controllers x conditions x cases
    assert [(r["controller"], r["condition"]) for r in rows[::2]] == [
        (c, cond) for c in ("pd-1ms", "lqr", "lqr-delay", "lqr-track", "lqr-track-accel",
                            "lqr-track-jerk", "lqr-track-act", "lqr-track-pred", "lqr-track-int")
        for cond in ("nominal", "noise")]
    assert [r["case"] for r in rows[:2]] == ["paper", "rest+0.0020"]
    assert {r["episode_seed"] for r in rows} == {"0", "1"}
    assert {r["control_dt"] for r in rows if r["controller"] == "pd-1ms"} == {"0.001"}
    assert {r["control_dt"] for r in rows if r["controller"].startswith("lqr")} == {"0.01"}
    for r in rows:
        assert r["status"] == "ok" and r["success"] in ("0.0", "1.0")
        assert all(not math.isnan(float(r[m])) for m in METRIC_NAMES)
    lqr_nominal = [r for r in rows if r["controller"] == "lqr" and r["condition"] == "nominal"]
    assert all(r["success"] == "1.0" for r in lqr_nominal)

    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["conditions"]) == ["nominal", "noise"]
    assert list(summary["families"]) == ["pd-1ms", "lqr", "lqr-delay", "lqr-track",
                                         "lqr-track-accel", "lqr-track-jerk", "lqr-track-act",
                                         "lqr-track-pred", "lqr-track-int"]
    for c in summary["controllers"].values():
        for st in c["conditions"].values():
            assert 0 <= st["success_rate"] <= 1 and st["J_mean"] > 0 and st["n_cases"] == 2
    assert summary["families"]["lqr"]["conditions"]["nominal"]["success_rate"] == 1.0
    assert summary["n_cases"] == 2 and summary["n_reused"] == 0

    md = (out / "robustness.md").read_text()
    assert "| `lqr` | switched LQR | 1 | 100 % · " in md and "`noise`" in md
    # Labels are short and each id shown is defined once under the table; the informed LQRs'
    # fallback is said once.
    table = rr.family_table(summary)
    labels = [line.split(" | ")[1] for line in table.splitlines()[2:]]
    assert labels and max(map(len, labels)) <= 31
    for fam in summary["families"]:
        assert md.count(f"* `{fam}`: ") == 1, fam
    assert md.count("act as the switched LQR") == 1 and "where there is no reference)" not in md
    assert not judgements(md)
    assert "observation_noise=0.003" in md and "![robustness](robustness.png)" in md
    png = (out / "robustness.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    text = readme.read_text()
    assert "STALE-BLOCK" not in text and text.startswith("# x\n") and text.endswith("## After\n")
    assert "| `pd-1ms` | tanh-PD, mt_gym gains, 1 ms | 1 |" in text
    assert "robust/robustness.png" in text
    assert len(list((out / "cache").glob("*.json"))) == 18


def test_resume_skips_done_work_and_results_do_not_depend_on_order(tmp_path, monkeypatch):
    calls: list[str] = []
    real = rb.run_policy

    def counting(name, *args, **kwargs):
        calls.append(f"{name}/{kwargs['env_kwargs']}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(rb, "run_policy", counting)
    monkeypatch.setattr(rr, "_plot", lambda path, summary: None)  # tested above
    base = dict(agents_dir="", controllers=("lqr",), max_cases=2, update_readme="", progress=False)
    out = tmp_path / "a"
    rb.run_robustness(RobustnessConfig(conditions=("noise",), out_dir=str(out), **base))
    assert len(calls) == 1
    summary = rb.run_robustness(RobustnessConfig(conditions=("nominal", "noise"),
                                                  out_dir=str(out), resume=True, **base))
    assert len(calls) == 2 and summary["n_reused"] == 1  # only nominal was run
    first = (out / "robustness.csv").read_text()

    def fail(*args, **kwargs):
        raise AssertionError("resume recomputed a finished result")

    monkeypatch.setattr(rb, "run_policy", fail)
    readme = tmp_path / "README.md"
    readme.write_text("<!-- robustness:start -->\n<!-- robustness:end -->\n")
    summary = rb.run_robustness(RobustnessConfig(conditions=("noise", "nominal"),
                                                  out_dir=str(out), resume=True,
                                                  **{**base, "update_readme": str(readme)}))
    assert summary["n_reused"] == 2 and (out / "robustness.csv").read_text() == first
    # the README states the rollouts' own time, and that this run reused them
    compute = round(summary["compute_time_s"])
    assert (f"(the rollouts took {compute} s in all; this run computed 0 of 2 results, the "
            "rest from the cache, in ") in readme.read_text()

    # a fresh run in the other order gives the same csv
    monkeypatch.setattr(rb, "run_policy", counting)
    fresh = tmp_path / "b"
    rb.run_robustness(RobustnessConfig(conditions=("nominal", "noise"), out_dir=str(fresh),
                                        **base))
    assert (fresh / "robustness.csv").read_text() == first
    # a stale entry (other cases) is recomputed, not reused
    n = len(calls)
    with pytest.warns(UserWarning, match="another key .*recomputing and replacing it"):
        summary = rb.run_robustness(RobustnessConfig(conditions=("nominal",), out_dir=str(out),
                                                      resume=True, **{**base, "max_cases": 1}))
    assert len(calls) == n + 1 and summary["n_reused"] == 0


def test_a_combined_condition_runs_after_the_tables_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setattr(rr, "_plot", lambda path, summary: None)  # tested above
    config = RobustnessConfig(agents_dir="", controllers=("lqr-track-accel",), max_cases=1,
                              conditions=("tracking+delay", "tracking"), update_readme="",
                              progress=False, out_dir=str(tmp_path))
    summary = rb.run_robustness(config)
    assert list(summary["conditions"]) == ["tracking", "tracking+delay"]
    stats = summary["controllers"]["lqr-track-accel"]["conditions"]
    assert stats["tracking+delay"]["J_mean"] != stats["tracking"]["J_mean"]  # the delay acts
    assert (tmp_path / "cache" / "lqr-track-accel__tracking+delay.json").is_file()
    with open(tmp_path / "robustness.csv") as f:
        assert {row["condition"] for row in csv.DictReader(f)} == {"tracking", "tracking+delay"}
    again = rb.run_robustness(dataclasses.replace(config, resume=True))
    assert again["n_reused"] == 2


# -- the LQR told what a condition adds ----------------------------------------------------------

def _informed_rows(name: str, condition: str, cases) -> list[dict]:
    spec = next(s for s in rb.controller_specs(RobustnessConfig(agents_dir="")) if s.name == name)
    return rb._run_unit(spec, rc.CONDITIONS[condition], cases, BenchmarkCost())["rows"]


def test_delay_predictor_is_the_lqr_without_delay_and_undoes_the_delay():
    # the paper's case, and two the delayed LQR terminates on (rest+0.1000, random-08)
    cases = [benchmark_cases()[k] for k in (0, 14, 29)]
    spec = next(s for s in rb.informed_specs(RobustnessConfig()) if s.name == "lqr-delay")
    assert spec.policy(rc.CONDITIONS["delay"]).delay == 1
    assert spec.policy(rc.CONDITIONS["nominal"]).delay == 0
    lqr = {c: _informed_rows("lqr", c, cases) for c in ("nominal", "noise", "delay")}
    for c in ("nominal", "noise"):  # no delay: the same actions, so the same rows
        assert _informed_rows("lqr-delay", c, cases) == lqr[c]
    delayed = _informed_rows("lqr-delay", "delay", cases)
    assert [r["terminated"] for r in lqr["delay"]] == [False, True, True]
    # with the predictor the delayed loop is the undelayed one (tests/test_predictor.py)
    assert [r["success"] for r in delayed] == [1.0, 1.0, 1.0]
    for d, n in zip(delayed, lqr["nominal"], strict=True):
        assert d["J"] == pytest.approx(n["J"], rel=1e-5)


@pytest.mark.parametrize("name", ["lqr-track", "lqr-track-accel", "lqr-track-jerk"])
def test_tracking_lqr_sees_the_reference_and_is_the_lqr_elsewhere(name):
    cases = benchmark_cases()[:3] + [benchmark_cases()[14]]
    spec = next(s for s in rb.informed_specs(RobustnessConfig()) if s.name == name)
    assert spec.full_observation and not rb.analytic_specs(RobustnessConfig())[1].full_observation
    for c in ("nominal", "delay"):
        assert _informed_rows(name, c, cases) == _informed_rows("lqr", c, cases)
    track = _informed_rows(name, "tracking", cases)
    blind = _informed_rows("lqr", "tracking", cases)
    assert [r["success"] for r in track] == [1.0] * 4  # the 1 mm band on every case
    assert [r["success"] for r in blind] == [0.0] * 4  # the LQR lags the target by more
    assert all(t["ise"] < b["ise"] for t, b in zip(track, blind, strict=True))
    if name == "lqr-track-accel":  # the acceleration's feed-forward: a fifth of the ramp's error
        ramp = _informed_rows("lqr-track", "tracking", cases)
        assert all(5 * t["rms_final"] < r["rms_final"] for t, r in zip(track, ramp, strict=True))
    if name == "lqr-track-jerk":  # and the jerk's: a third less than the acceleration's alone
        accel = _informed_rows("lqr-track-accel", "tracking", cases)
        assert all(1.5 * t["rms_final"] < a["rms_final"]
                   for t, a in zip(track, accel, strict=True))


def test_the_compensated_tracker_removes_most_of_the_linear_trackers_error():
    cases = benchmark_cases()[:3] + [benchmark_cases()[14]]
    spec = next(s for s in rb.informed_specs(RobustnessConfig()) if s.name == "lqr-track-act")
    assert spec.full_observation
    track = _informed_rows("lqr-track-act", "tracking", cases)
    jerk = _informed_rows("lqr-track-jerk", "tracking", cases)
    assert [r["success"] for r in track] == [1.0] * 4
    assert all(20 * t["rms_final"] < j["rms_final"] for t, j in zip(track, jerk, strict=True))


def test_sensor_noise_reproduces_from_the_episode_seeds():
    cases = benchmark_cases()[:3]
    cost, lqr = BenchmarkCost(), SwitchedLQR()
    kwargs = rc.CONDITIONS["noise"].env_kwargs

    def rows(cases, seeds, env_kwargs=kwargs):
        run = run_policy("lqr", "lqr", lqr, 0.01, cases, cost, env_kwargs=env_kwargs,
                         episode_seeds=seeds, keep_trajectories=False)
        return {r["case"]: r for r in run.rows}

    a = rows(cases, [0, 1, 2])
    assert rows(cases, [0, 1, 2]) == a
    assert rows(cases[::-1], [2, 1, 0]) == a  # per case, not per position in the run
    other = rows(cases, [5, 6, 7])
    assert all(other[c.name]["J"] != a[c.name]["J"] for c in cases)
    clean = rows(cases, [0, 1, 2], env_kwargs={})
    assert all(clean[c.name]["J"] != a[c.name]["J"] for c in cases)  # the noise is on


def test_randomised_agents_are_found_and_named(tmp_path):
    pytest.importorskip("stable_baselines3")
    src = ROOT / "agents" / "ppo" / "AgonistAntagonist-v0_1"
    if not (src / "AgonistAntagonist-v0.zip").is_file():
        pytest.skip("no shipped PPO agent")
    rid = RANDOMIZED_ENV_ID
    dst = tmp_path / "agents" / "ppo" / f"{rid}_1"
    (dst / rid).mkdir(parents=True)
    shutil.copy(src / "AgonistAntagonist-v0.zip", dst / f"{rid}.zip")
    for name in ("config.yml", "args.yml", "mt_gym.yml", "vecnormalize.pkl", "vecnormalize.npz"):
        if (src / "AgonistAntagonist-v0" / name).is_file():
            shutil.copy(src / "AgonistAntagonist-v0" / name, dst / rid / name)
    args = RobustnessConfig(agents_dir=str(tmp_path / "agents"), controllers=("ppo-rand",),
                             conditions=("nominal",), max_cases=1, update_readme="", progress=False,
                             out_dir=str(tmp_path / "out"))
    from mt_gym.rl.loading import robustness_agents

    specs = rb.controller_specs(args, robustness_agents(args))
    assert [(s.name, s.family, s.seed, s.control_dt) for s in specs] == [
        ("ppo-rand-1", "ppo-rand", 1, 0.01)]
    cases = benchmark_cases()[:1]
    res = Result(specs[0], rc.CONDITIONS["nominal"], rb._run_unit(
        specs[0], rc.CONDITIONS["nominal"], cases, BenchmarkCost())["rows"], 0.0, False)
    summary = rr.summarise([res], [rc.CONDITIONS["nominal"]])
    assert list(summary["controllers"]) == ["ppo-rand-1"]
    assert "| `ppo-rand` | PPO, rand. | 1 | " in rr.family_table(summary)
    # A family that was not run is not mentioned: no "not found" lines.
    both = rr.summarise([res, Result(specs[0], rc.CONDITIONS["noise"], res.rows, 0.0, False)],
                        [rc.CONDITIONS["nominal"], rc.CONDITIONS["noise"]])
    sentence = rr._comparison_sentence(both, "agents")
    assert "not found" not in sentence and "`ppo` " not in sentence


def test_randomized_agents_table_shows_the_configs_and_summarises_the_mismatches(tmp_path):
    folder = tmp_path / "ppo" / f"{RANDOMIZED_ENV_ID}_2" / RANDOMIZED_ENV_ID
    folder.mkdir(parents=True)
    (folder / "config.yml").write_text(
        "trained_timesteps: 1000\nwall_time_s: 12.5\ncommand: mt-gym train --seed 2\n"
        "best: {timesteps: 800, success_rate: 1.0, mean_J: 0.02}\n", encoding="utf-8")
    conditions = {"nominal": {"success_rate": 1.0, "J_mean": 0.02},
                  "mass-x2": {"success_rate": 0.5, "J_mean": 0.1},
                  "tau-x1.5": {"success_rate": 0.0, "J_mean": 0.3},
                  "noise": {"success_rate": 0.0, "J_mean": 9.0}}
    summary = {"conditions": dict.fromkeys(conditions),
               "controllers": {"lqr": {"family": "lqr", "seed": None, "conditions": conditions},
                               "ppo-rand-2": {"family": "ppo-rand", "seed": 2,
                                              "conditions": conditions}}}
    import yaml

    agents = {"ppo-rand-2": (yaml.safe_load((folder / "config.yml").read_text()), folder.parent)}
    table = rr.randomized_agents_table(summary, agents)
    row = next(line for line in table.splitlines() if line.startswith("| `ppo/"))
    # success 100 % nominal; over mass-x2 and tau-x1.5 only: 25 % and mean J 0.2
    assert row == (f"| `ppo/{RANDOMIZED_ENV_ID}_2` | 1000 | 12.5 | nominal plant | "
                   "800, 100 %, 0.02 | 100 % | 25 % | 0.2 |")
    agents["ppo-rand-2"][0]["args"] = {"validate_on": "training"}
    table = rr.randomized_agents_table(summary, agents)
    assert "| 12.5 | training plants, far starts | 800, 100 %" in table
    assert "lqr" not in table and "* `ppo-rand-2`: `mt-gym train --seed 2`" in table
    # the validation curve: none without evaluations.npz; else up to 10 points, ends included
    assert "* `ppo-rand-2`: –" in table
    steps = np.r_[np.arange(1, 30) * 1000, 29_064]
    np.savez(folder.parent / "evaluations.npz", timesteps=steps,
             successes=np.tile(np.linspace(0, 1, 30)[:, None], (1, 4)),
             costs=np.full((30, 4), 0.5))
    curve = rr.validation_curve(folder.parent).split(", ")
    assert len(curve) == 10 and curve[0] == "1k: 0 % · 0.5" and curve[-1] == "29064: 100 % · 0.5"
    assert f"* `ppo-rand-2`: {', '.join(curve)}" in rr.randomized_agents_table(summary, agents)
    # agents record the exported policy's validation (mt-gym train --export final)
    agents["ppo-rand-2"][0]["exported_validation"] = {"timesteps": 1000, "success_rate": 0.5,
                                                      "mean_J": 0.07}
    assert "| 1000, 50 %, 0.07 |" in rr.randomized_agents_table(summary, agents)


@over_shipped_agents(RANDOMIZED_ENV_ID)
def test_shipped_randomised_agent_reproduces_the_committed_results(folder):
    # Every constant and step of the closed loop is computed in mt_gym.portable arithmetic, so
    # the committed rows come back bit for bit on any x86-64 CPU, with the compiled step or
    # the numpy one (tests/dispatch_levels.py runs this test under each dispatch level). These
    # agents' closed loops amplify round-off (an ulp becomes up to 40 % in J), so nothing
    # looser than equality would show that.
    from mt_gym.rl.loading import load_agent

    agent = load_agent(folder, RANDOMIZED_ENV_ID)
    from mt_gym.benchmark.learned import plant_family

    # named, and observing, as the robustness run has it: {family}-rand-{seed}; an agent of
    # the tracking task sees the reference's entries (zeros where there is none)
    name = f"{plant_family(agent.config, randomized=True)}-{agent.config['seed']}"
    wrapper = None if agent.observation_size > 6 else rc.base_observation
    with open(ROOT / "results" / "robustness" / "robustness.csv", encoding="utf-8") as f:
        committed = {(r["condition"], r["case"]): r for r in csv.DictReader(f)
                     if r["controller"] == name}
    cases = benchmark_cases()[:3]
    for condition in ("nominal", "f0m-x0.5"):
        run = run_policy(name, "rand", agent, 0.01, cases, BenchmarkCost(),
                         env_kwargs=rc.CONDITIONS[condition].env_kwargs,
                         wrapper=wrapper, episode_seeds=[0, 1, 2])
        for case, row in zip(cases, run.rows, strict=True):
            ref = committed[(condition, case.name)]
            assert row["success"] == float(ref["success"])
            assert row["J"] == float(ref["J"])


def test_combined_conditions_get_a_table_of_their_own():
    def cell(success):
        return {"success_rate": success, "J_mean": 0.02}

    conditions = {"nominal": {}, "tracking": {}, "tracking+delay": {}}
    summary = {"conditions": conditions,
               "families": {"lqr": {"label": "switched LQR", "n_seeds": 1,
                                    "conditions": {c: cell(1.0) for c in conditions}}}}
    single, combined = rr.family_table(summary), rr.family_table(summary, combined=True)
    assert "`tracking`" in single and "`tracking+delay`" not in single
    assert "`tracking+delay`" in combined and "`nominal`" not in combined
    assert all(rc.condition(c).env_kwargs["reference"] for c in rc.TRACKING_COMBINED)
