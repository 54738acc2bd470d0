"""The layering of the package: physics and controllers know nothing of gymnasium."""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "mt_gym"
GYM_FREE = ["plant", "controllers", "analysis", "variants", "task.py", "cost.py"]


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


@pytest.mark.parametrize("part", GYM_FREE)
def test_no_gymnasium_import(part):
    target = ROOT / part
    files = [target] if target.is_file() else sorted(target.rglob("*.py"))
    for f in files:
        bad = [m for m in _imports(f) if m.split(".")[0] in ("gymnasium", "gym")]
        assert not bad, f"{f.relative_to(ROOT)} imports {bad}"


def test_core_import_needs_only_numpy_scipy_gymnasium():
    code = ("import sys, mt_gym, mt_gym.envs, mt_gym.controllers; "
            "heavy = {'torch', 'stable_baselines3', 'control', 'cvxpy', 'casadi', 'matplotlib', "
            "'pygame'} & set(m.split('.')[0] for m in sys.modules); print(sorted(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_replace_marked_block_replaces_or_appends(tmp_path):
    from mt_gym.files import replace_marked_block

    doc = tmp_path / "doc.md"
    doc.write_text("head\n<!-- x:start -->\nold\n<!-- x:end -->\ntail\n")
    replace_marked_block(doc, "x", "new")
    assert doc.read_text() == "head\n<!-- x:start -->\nnew\n<!-- x:end -->\ntail\n"
    with pytest.raises(ValueError, match="y:start"):
        replace_marked_block(doc, "y", "other")
    replace_marked_block(doc, "y", "other", append=True)
    assert doc.read_text().endswith("tail\n\n<!-- y:start -->\nother\n<!-- y:end -->\n")
    fresh = tmp_path / "new.md"
    replace_marked_block(fresh, "z", "only", append=True)
    assert fresh.read_text() == "<!-- z:start -->\nonly\n<!-- z:end -->\n"
