import subprocess
import sys

from mt_gym.cli import main


def test_help_lists_the_subcommands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "demo" in out and "reproduce" in out


def test_unknown_subcommand_fails():
    proc = subprocess.run([sys.executable, "-m", "mt_gym.cli", "fly"], capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown command" in proc.stderr


def test_demo_runs_end_to_end_and_writes_its_outputs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--horizon", "40"]) == 0
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if line.startswith("PD at")]
    assert len(lines) == 2
    assert "ran to the horizon" in lines[0] and "terminated" in lines[1]
    assert (tmp_path / "pd_rollout.png").stat().st_size > 10_000
    gif = (tmp_path / "pd_rollout.gif").read_bytes()
    assert gif[:6] in (b"GIF87a", b"GIF89a")
