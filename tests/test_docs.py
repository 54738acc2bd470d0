"""The documentation site: the tutorials run as written, and the generated pages cover every
registered id and every public module.

The code blocks of ``docs/tutorials/*.md``, ``docs/get-started.md`` and the README are
executed in a fresh temporary folder, in the order of the page: Python blocks in one
namespace (as a reader pasting them one after the other would), shell blocks with
``bash -euo pipefail``, with this checkout's ``mt_gym`` and the interpreter's ``mt-gym`` and
``python`` first on the ``PATH``. Two markers, HTML comments that
the site does not show, say what is not run:

* ``<!-- no-test: REASON -->`` on the line before a block: the block is skipped (a cluster, a
  long run), and the page says why in its text;
* ``<!-- docs-test: slow -->`` anywhere in a page: the page runs only with ``-m slow``; by
  default its Python blocks are compiled and every ``--flag`` of its ``mt-gym ...`` and
  ``python -m rl_zoo3...`` commands is checked against that command's ``--help``.

The budgets are those printed in the tutorials (``--n-timesteps 256``, ``--max-cases 2``, ...).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the tutorials, and the pages whose snippets a new user pastes first
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md")) + [ROOT / "docs" / "get-started.md",
                                                                  ROOT / "README.md"]
NO_TEST = re.compile(r"^<!-- no-test: (?P<reason>.+\S) -->$")
SLOW = "<!-- docs-test: slow -->"
SHELL = {"bash", "sh", "shell", "console"}


@dataclass
class Block:
    lang: str
    code: str
    line: int
    skip: str  # the no-test reason, '' when the block runs


def blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file, with their no-test markers."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found, i = [], 0
    while i < len(lines):
        m = re.match(r"^```(\w*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        start, body = i, []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        if i == len(lines):
            raise AssertionError(f"{path}:{start + 1}: unclosed code block")
        prev = next((ln for ln in reversed(lines[:start]) if ln.strip()), "")
        marker = NO_TEST.match(prev.strip())
        found.append(Block(m[1].lower(), "\n".join(body) + "\n", start + 1,
                           marker["reason"] if marker else ""))
        i += 1
    return found


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update({"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg",
                "PYTHONHASHSEED": "0", "NO_MKDOCS_2_WARNING": "1"})
    return env


def run_page(path: Path, folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run every block of ``path`` that is not marked no-test, in ``folder``."""
    monkeypatch.chdir(folder)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict[str, object] = {"__name__": "__tutorial__"}
    for block in blocks(path):
        if block.skip:
            continue
        where = f"{path.relative_to(ROOT)}:{block.line}"
        if block.lang == "python":
            exec(compile(block.code, where, "exec"), namespace)  # noqa: S102 - the tutorial itself
        elif block.lang in SHELL:
            proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block.code], cwd=folder,
                                  env=_env(), capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, f"{where} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"


def _is_slow(path: Path) -> bool:
    return SLOW in path.read_text(encoding="utf-8")


def _requires(path: Path) -> list[str]:
    """The optional packages a page's code imports, to skip it cleanly where an extra is
    missing."""
    text = path.read_text(encoding="utf-8")
    wanted = {"stable_baselines3": ("load_agent", "stable_baselines3", "mt-gym train", "rl_zoo3"),
              "rl_zoo3": ("rl_zoo3",), "ray": ("mt-gym sweep",), "cvxpy": ("mt_gym.analysis",),
              "matplotlib": ("mt-gym robustness", "mt-gym benchmark"),
              "jax": ("mt_gym.jax",), "optax": ("mt_gym.jax.ppo",)}
    return [mod for mod, needles in wanted.items() if any(n in text for n in needles)]


def _skip_without_extras(path: Path) -> None:
    for module in _requires(path):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{path.name} needs {module}")


FAST = [p for p in TUTORIALS if not _is_slow(p) and p.stem != "index"]
SLOW_PAGES = [p for p in TUTORIALS if _is_slow(p)]


def test_there_are_tutorials_and_every_one_has_code():
    assert {p.stem for p in TUTORIALS} >= {"train", "zoo", "shipped-agent", "score", "design-pd",
                                           "robustness", "sweep"}
    for path in TUTORIALS:
        if path.stem != "index":
            assert [b for b in blocks(path) if not b.skip], f"{path.name} has no code that runs"
    assert [b for b in blocks(ROOT / "README.md") if b.lang == "python" and not b.skip]


def test_blocks_that_do_not_run_say_why_and_are_only_those_marked(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n\n```python\nx = 1\n```\n\n<!-- no-test: needs a cluster -->\n"
                    "```bash\nray start --head\n```\n", encoding="utf-8")
    found = blocks(page)
    assert [(b.lang, b.skip) for b in found] == [("python", ""), ("bash", "needs a cluster")]
    for path in TUTORIALS:  # a marker must carry a reason and sit right before a block
        text = path.read_text(encoding="utf-8").splitlines()
        for k, line in enumerate(text):
            if line.startswith("<!-- no-test"):
                assert NO_TEST.match(line), f"{path.name}:{k + 1}: no reason given"
                nxt = next(ln for ln in text[k + 1:] if ln.strip())
                assert nxt.startswith("```"), f"{path.name}:{k + 1}: marker not before a block"


@pytest.mark.parametrize("path", FAST, ids=[p.stem for p in FAST])
def test_tutorial_runs_as_written(path, tmp_path, monkeypatch):
    _skip_without_extras(path)
    run_page(path, tmp_path, monkeypatch)


@pytest.mark.slow
@pytest.mark.parametrize("path", SLOW_PAGES, ids=[p.stem for p in SLOW_PAGES])
def test_slow_tutorial_runs_as_written(path, tmp_path, monkeypatch):
    _skip_without_extras(path)
    run_page(path, tmp_path, monkeypatch)


def _commands(code: str) -> list[list[str]]:
    """The ``mt-gym ...`` and ``python -m rl_zoo3...`` command lines of a shell block, as
    words (line continuations joined, variables left as they are)."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if words[:1] == ["mt-gym"] or words[:3] and words[:2] == ["python", "-m"] \
                and words[2].startswith("rl_zoo3"):
            out.append(words)
    return out


#: Prints the ``--help`` of each command named in argv (``mt-gym SUB`` or a module run with
#: ``-m``), separated by a line ``=== i``, in one process (the heavy imports happen once).
_HELPS = """
import contextlib, io, runpy, sys
for i, head in enumerate(sys.argv[1:]):
    words, buf = head.split(), io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            if words[0] == "mt-gym":
                from mt_gym.cli import main
                main([*words[1:], "--help"])
            else:
                sys.argv = [words[2], "--help"]
                runpy.run_module(words[2], run_name="__main__")
        except SystemExit:
            pass
    print(f"=== {i}")
    print(buf.getvalue())
"""


@pytest.mark.parametrize("path", SLOW_PAGES, ids=[p.stem for p in SLOW_PAGES])
def test_slow_tutorial_smoke_code_compiles_and_flags_exist(path):
    """The default run's check of a slow page: its Python compiles, and the flags its commands
    use are flags of those commands (``--help``)."""
    _skip_without_extras(path)
    used: list[tuple[tuple[str, ...], list[str], int]] = []
    for block in blocks(path):
        if block.lang == "python":
            compile(block.code, f"{path.name}:{block.line}", "exec")
        elif block.lang in SHELL:
            for words in _commands(block.code):
                head = tuple(words[:2] if words[0] == "mt-gym" else words[:3])
                used.append((head, words[len(head):], block.line))
    heads = sorted({h for h, _, _ in used})
    proc = subprocess.run([sys.executable, "-c", _HELPS, *(" ".join(h) for h in heads)], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    texts = re.split(r"^=== \d+$", proc.stdout, flags=re.M)[1:]
    assert len(texts) == len(heads), proc.stdout[-2000:]
    helps = dict(zip(heads, texts, strict=True))
    for head, rest, line in used:
        assert "usage:" in helps[head], (head, helps[head][-500:])
        for flag in (w.split("=")[0] for w in rest if w.startswith("-") and w != "-"):
            assert re.search(rf"(^|[\s,\[]){re.escape(flag)}([\s,=\]]|$)", helps[head], re.M), \
                f"{path.name}:{line}: {' '.join(head)} has no flag {flag}"


# -- the generated pages --------------------------------------------------------------------------

def _hooks():
    spec = importlib.util.spec_from_file_location("mt_gym_docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _site_files():
    """The site's files and navigation as ``mkdocs build`` sees them after the hooks (without
    rendering: the pages' Markdown is not converted)."""
    pytest.importorskip("mkdocs")
    from mkdocs.config import load_config
    from mkdocs.structure.files import get_files

    hooks = _hooks()
    config = load_config(str(ROOT / "mkdocs.yml"))
    config = hooks.on_config(config)
    config.plugins._current_plugin = "hooks"  # what mkdocs sets while a hook runs
    files = hooks.on_files(get_files(config), config)
    return hooks, config, files


def _nav_pages(nav) -> list[str]:
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += _nav_pages(value) if isinstance(value, list) else [value]
    return out


def test_the_site_has_a_card_per_registered_id_and_an_api_page_per_module():
    import gymnasium

    import mt_gym

    hooks, config, files = _site_files()
    ours = [i for i, s in gymnasium.registry.items() if str(s.entry_point).startswith("mt_gym")]
    assert set(ours) >= set(mt_gym.ENV_IDS)
    nav = _nav_pages(config["nav"])
    for env_id in ours:
        page = files.get_file_from_path(f"envs/{env_id}.md")
        assert page is not None and f"envs/{env_id}.md" in nav
        text = page.content_string
        spec = gymnasium.spec(env_id)
        env = gymnasium.make(env_id)
        assert f"shape={env.observation_space.shape}" in text  # the id's own spaces
        assert f"{env.spec.max_episode_steps} steps" in text
        for section in ("Action Space", "Observation Space", "Rewards", "Starting State",
                        "Termination", "Truncation", "Arguments", "Version History"):
            assert f"## {section}" in text, (env_id, section)
        assert str(spec.kwargs or "none") in text
    # every public module of the source tree, found independently of the hook's walk
    modules = {".".join(p.relative_to(ROOT).with_suffix("").parts[:-1] if p.name == "__init__.py"
                        else p.relative_to(ROOT).with_suffix("").parts)
               for p in (ROOT / "mt_gym").rglob("*.py")}
    public = {m for m in modules if not any(part.startswith("_") for part in m.split("."))}
    documented = set()
    for f in files:
        if f.src_uri.startswith("api/"):
            documented |= set(re.findall(r"^::: (\S+)", f.content_string, re.M))
            assert f.src_uri in nav
    assert public <= documented, public - documented
    assert {"mt_gym.envs", "mt_gym.controllers", "mt_gym.analysis", "mt_gym.benchmark",
            "mt_gym.variants"} <= documented


def test_a_newly_registered_id_gets_its_card():
    import gymnasium

    import mt_gym  # noqa: F401 - registers the ids

    new = "AgonistAntagonistDocsProbe-v0"
    gymnasium.register(id=new, entry_point="mt_gym.envs:make_env_with_horizon",
                       kwargs={"observation_delay": 1})
    try:
        hooks, config, files = _site_files()
        page = files.get_file_from_path(f"envs/{new}.md")
        assert page is not None and f"envs/{new}.md" in _nav_pages(config["nav"])
        assert "'observation_delay': 1" in page.content_string
    finally:
        del gymnasium.registry[new]


def test_includes_resolve_and_links_reach_the_repository_files():
    """Every page's includes exist, and a file a page links to outside ``docs/`` is in the site
    (the figures of the results pages)."""
    hooks, config, files = _site_files()
    for f in files.documentation_pages():
        real = hooks._REAL.get(f.src_uri, ROOT / "docs" / f.src_uri)
        if real.is_file():
            text = hooks.expand_includes(real.read_text(encoding="utf-8"), real)
            assert not hooks.INCLUDE.search(text)
            for target in hooks.local_targets(text, real):
                assert files.get_file_from_path(hooks.site_uri(target)) is not None, (f.src_uri, target)
    for figure in ("results/paper/fig4_position_error.png", "results/benchmark/paper_case.png",
                   "results/robustness/robustness.png", "results/certify/certify.png"):
        assert files.get_file_from_path(f"repo/{figure}") is not None, figure
    # a link written for one file stays right when its text is included into another
    text = hooks.rebase_links("![a](results/x.png) [b](#top) [c](https://x.org/y)",
                              ROOT / "README.md", ROOT / "docs" / "results" / "page.md")
    assert text == "![a](../../results/x.png) [b](#top) [c](https://x.org/y)"


@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    import gymnasium

    import mt_gym  # noqa: F401

    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(tmp_path / "site")], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    for env_id, spec in gymnasium.registry.items():
        if str(spec.entry_point).startswith("mt_gym"):
            assert (tmp_path / "site" / "envs" / env_id / "index.html").is_file()
