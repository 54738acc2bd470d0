"""Exported policies (``results/jax``: the JAX-trained PPO and the gradient-trained controller;
``results/imitation``: behaviour cloning and DAgger from the optimum) as rows of the benchmark,
and as controllers of the robustness run and the certification, through one hook
(:mod:`mt_gym.benchmark.exported`, ``--policies``); numpy only, no JAX."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from mt_gym.benchmark import BenchmarkConfig, run_benchmark
from mt_gym.benchmark.exported import COMMITTED_POLICIES, ExportedPolicy, load_policies
from mt_gym.benchmark.robustness import RobustnessConfig
from mt_gym.benchmark.robustness.run import controller_specs
from mt_gym.cli.scoring import scored_policies, with_policies

ROOT = Path(__file__).resolve().parents[1]
JAX = ROOT / "results" / "jax"
PATTERNS = tuple(str(ROOT / p) for p in COMMITTED_POLICIES)
#: The committed exported policies, in the order load_policies gives them.
SEEDS = {"jax-ppo": 4, "jax-ppo-residual": 16, "jax-bptt": 10, "bc": 10, "dagger": 10}
#: The folder of each family's files and summary.json.
FOLDERS = {"jax-ppo": JAX / "ppo", "jax-ppo-residual": JAX / "ppo_residual",
           "jax-bptt": JAX / "bptt", "bc": ROOT / "results" / "imitation" / "bc",
           "dagger": ROOT / "results" / "imitation" / "dagger"}
NAMES = [f"{family}-{seed}" for family, n in SEEDS.items() for seed in range(n)]


def _summary(family: str) -> dict:
    return json.loads((FOLDERS[family] / "summary.json").read_text())


def test_committed_policies_load_with_their_training_records():
    policies = load_policies(PATTERNS)
    assert [p.name for p in policies] == NAMES
    for p in policies:
        family = p.config["algo"]
        summary = _summary(family)
        # the seeds of a run share its time
        assert p.config["wall_time_s"] == summary["wall_s"] / summary["seeds"]
        if family.startswith("jax-"):  # the imitation scripts compile nothing
            assert p.config["compile_s"] == summary["compile_s"] / summary["seeds"]
        else:
            assert "compile_s" not in p.config
        assert p.config["hyperparams"]["env_kwargs"]["control_dt"] == p.control_dt == 0.01
        assert p.files["model"].name == f"{family}_{p.config['seed']}.npz"
    # the same patterns twice, or a pattern that matches nothing, change nothing
    assert [p.name for p in load_policies(PATTERNS + PATTERNS + ("/nonexistent/*.npz",))] == \
        [p.name for p in policies]


def test_a_file_of_no_known_family_is_refused(tmp_path):
    import shutil

    bad = tmp_path / "mine_0.npz"
    shutil.copy(JAX / "bptt" / "jax-bptt_0.npz", bad)
    with pytest.raises(ValueError, match="jax-ppo"):
        load_policies((str(bad),))
    with pytest.raises(ValueError, match="family"):
        ExportedPolicy.from_file(tmp_path / "jax-ppo_x.npz")


def test_patterns_matching_nothing_are_said(capsys):
    assert scored_policies(("/nonexistent/*.npz",)) == []
    assert "no exported policy matches" in capsys.readouterr().err
    assert scored_policies(()) == []
    assert capsys.readouterr().err == ""


def test_benchmark_scores_them_as_rows_with_their_training_time(tmp_path):
    """On two cases: a family per exported kind (the four PPO seeds one family), each row
    scored by the benchmark's runner, the training time from the summary beside the files,
    labels and definitions in the tables, and no row in the zoo agents' table."""
    policies = load_policies(PATTERNS)
    out = tmp_path / "bench"
    agents_readme = tmp_path / "agents" / "README.md"
    agents_readme.parent.mkdir()
    agents_readme.write_text("x\n<!-- agents:start -->\nold\n<!-- agents:end -->\n")
    readme = tmp_path / "README.md"
    readme.write_text("<!-- benchmark:start -->\n<!-- benchmark:end -->\n")
    summary = run_benchmark(BenchmarkConfig(
        agents_dir=str(agents_readme.parent), out_dir=str(out), max_cases=2, optimal=False,
        update_readme=str(readme), save_trajectories="none", progress=False), policies)
    fams = summary["families"]
    rows = list(csv.DictReader((out / "benchmark.csv").open()))
    for family, n in SEEDS.items():
        record = _summary(family)
        assert fams[family]["n_seeds"] == n == record["seeds"]
        assert fams[family]["training_wall_s"] == pytest.approx(record["wall_s"] / n, rel=1e-12)
        assert {r["controller"] for r in rows if r["family"] == family} == \
            {f"{family}-{s}" for s in range(n)}
    assert all(r["control_dt"] == "0.01" and r["status"] == "ok" for r in rows
               if r["family"] in SEEDS)
    for doc in ((out / "benchmark.md").read_text(), readme.read_text()):
        assert "| `jax-ppo` |" in doc and "* `jax-ppo` (PPO in JAX (mt_gym.jax.ppo)): " in doc
        assert "| `jax-bptt` |" in doc and "* `jax-bptt` (gradient-trained (BPTT), JAX): " in doc
        assert "| `dagger` |" in doc and "* `dagger` (DAgger from J*): " in doc
    assert "<!-- agents:start -->\nold\n" in agents_readme.read_text()  # max_cases: untouched


def test_benchmark_cli_takes_policies_and_none(tmp_path, monkeypatch, capsys):
    from mt_gym.cli.benchmark import main

    cache = ROOT / "results" / "benchmark" / "optimal_cache"
    monkeypatch.chdir(tmp_path)
    args = ["--agents-dir", "", "--max-cases", "1", "--optimal-cache", str(cache),
            "--save-trajectories", "none", "--no-progress"]
    assert main([*args, "--out-dir", "a", "--policies", str(JAX / "bptt" / "*.npz")]) == 0
    assert "jax-bptt" in json.loads((tmp_path / "a" / "summary.json").read_text())["families"]
    assert main([*args, "--out-dir", "b", "--policies"]) == 0
    families = json.loads((tmp_path / "b" / "summary.json").read_text())["families"]
    assert not set(families) & set(SEEDS)
    capsys.readouterr()
    # the default patterns from another folder than the repository's root: none, said so
    assert scored_policies(COMMITTED_POLICIES) == []
    assert "no exported policy matches --policies results/jax" in capsys.readouterr().err


def test_agents_dir_empty_means_the_analytic_controllers_only_unless_policies_are_given():
    from mt_gym.cli.scoring import parse_scoring_config

    def parsed(cls, argv):
        return parse_scoring_config(cls, argv, "prog", "").policies

    assert parsed(BenchmarkConfig, ["--agents-dir", ""]) == ()
    assert parsed(RobustnessConfig, ["--agents-dir", "", "--policies", "x.npz"]) == ("x.npz",)
    assert parsed(BenchmarkConfig, []) == COMMITTED_POLICIES


def test_robustness_and_certify_take_them_through_the_same_hook():
    """``with_policies`` adds them to the nominal env's agents; the robustness run selects them
    by family or name (``--controllers jax-bptt jax-ppo-1``), and the certification, which
    runs the robustness run's selection, gets the same controllers."""
    from mt_gym.benchmark.certify import CertifyConfig

    agents = with_policies({}, PATTERNS)
    assert [a.name for a in agents["AgonistAntagonist-v0"]] == NAMES
    config = RobustnessConfig(agents_dir="", controllers=("jax-bptt-0", "jax-ppo-1"))
    specs = controller_specs(config, agents)
    assert [(s.name, s.family, s.control_dt) for s in specs] == [
        ("jax-ppo-1", "jax-ppo", 0.01), ("jax-bptt-0", "jax-bptt", 0.01)]
    certify = CertifyConfig(agents_dir="", controllers=("jax-bptt",), policies=PATTERNS)
    assert certify.robustness_config().policies == PATTERNS
    assert [s.name for s in controller_specs(certify.robustness_config(), agents)] == \
        [f"jax-bptt-{seed}" for seed in range(10)]


def test_robustness_run_scores_one_on_a_condition(tmp_path):
    from mt_gym.benchmark.robustness import run_robustness

    agents = with_policies({}, (str(JAX / "bptt" / "jax-bptt_0.npz"),))
    summary = run_robustness(RobustnessConfig(
        agents_dir="", controllers=("jax-bptt",), conditions=("mass-x2",), max_cases=2,
        out_dir=str(tmp_path), progress=False), agents)
    rows = list(csv.DictReader((tmp_path / "robustness.csv").open()))
    assert {r["controller"] for r in rows} == {"jax-bptt-0"} and len(rows) == 2
    assert summary["n_results"] == 1
    assert "`jax-bptt`" in (tmp_path / "robustness.md").read_text()
