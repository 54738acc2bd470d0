import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from mt_gym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_the_subcommands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "demo" in out and "reproduce" in out


def test_unknown_subcommand_fails():
    proc = subprocess.run([sys.executable, "-m", "mt_gym.cli", "fly"], capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown command" in proc.stderr


def _table(out: str) -> dict[str, list[str]]:
    """The rows of the demo's printed table: controller -> its cells."""
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| controller")]
    return {r[0]: r[1:] for r in rows}


def test_demo_shows_the_paper_case_side_by_side_and_writes_its_outputs(tmp_path, capsys):
    cache = ROOT / "results" / "benchmark" / "optimal_cache"
    before = sorted((p.name, p.stat().st_mtime_ns) for p in cache.iterdir())
    out_dir = tmp_path / "demo"
    assert main(["demo", "--out-dir", str(out_dir), "--horizon", "5", "--no-gif",
                 "--optimal-cache", str(cache)]) == 0
    out = capsys.readouterr().out
    table = _table(out)
    has_rl = importlib.util.find_spec("stable_baselines3") is not None
    assert list(table) == ["pd-1ms", "lqr", *(["ppo-residual-track-31"] if has_rl else []),
                           "optimal"]
    assert has_rl or "no agent row" in out
    # columns: J, J / J*, settling, final |x~1| [mm], success
    assert table["optimal"][1] == "1" and table["optimal"][4] == "yes"
    assert table["pd-1ms"][2] == "∞" and table["pd-1ms"][4] == "no"  # 25 s to settle from 5 cm
    for name, (j, ratio, _, final, success) in table.items():
        assert float(ratio) >= 1.0, name  # no controller below J* on the case J* was solved for
        assert float(j) == pytest.approx(float(ratio) * float(table["optimal"][0]), rel=0.02)
        assert (success == "yes") <= (float(final) < 1.0), name
    assert "not a proven global minimum" in out
    pd = [line.split() for line in out.splitlines() if line.strip().startswith("PD at")]
    assert [p[2] for p in pd] == ["1", "10"] and "terminated" in pd[1] and "final" in pd[0]
    for name in ("paper_case.png", "pd_rollout.png"):
        assert (out_dir / name).stat().st_size > 10_000, name
    # J* is read, never solved into or written to the committed cache
    assert sorted((p.name, p.stat().st_mtime_ns) for p in cache.iterdir()) == before


def test_demo_shows_the_best_shipped_agent_of_the_committed_benchmark():
    from mt_gym.benchmark.report import best_agent
    from mt_gym.cli.demo import DemoConfig

    summary = json.loads((ROOT / "results" / "benchmark" / "summary.json").read_text())
    algo, folder = DemoConfig().agent.split("/")
    best = best_agent(summary)
    assert best is not None and best["name"].startswith(algo)
    assert folder == f"AgonistAntagonist-v0_{best['seed']}"


def test_demo_without_jstar_or_agent_says_so_and_animates_the_rest(tmp_path, capsys):
    assert main(["demo", "--out-dir", str(tmp_path / "d"), "--horizon", "1", "--agent", "",
                 "--optimal-cache", str(tmp_path / "no-cache")]) == 0
    out = capsys.readouterr().out
    table = _table(out)
    assert list(table) == ["pd-1ms", "lqr", "optimal (missing)"]
    assert table["lqr"][1] == "–" and table["optimal (missing)"] == ["–"] * 5
    assert "J*: not in" in out and not (tmp_path / "no-cache").exists()
    if importlib.util.find_spec("pygame") is not None:
        from PIL import Image

        with Image.open(tmp_path / "d" / "paper_case.gif") as gif:  # one panel per trajectory
            assert gif.format == "GIF" and gif.size == (600, 2 * 200) and gif.n_frames == 121


def test_demo_refuses_an_unknown_agent_in_one_line(tmp_path, capsys):
    assert main(["demo", "--out-dir", str(tmp_path), "--agent", "ppo/nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "agent: no agent folder" in err and "--agent ''" in err
    assert not any(tmp_path.iterdir())
