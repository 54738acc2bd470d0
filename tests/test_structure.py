"""The layering of the package, checked on the source: imports run one way, there are no
import circles, the physics and the controllers know nothing of gymnasium, only the command
line parses arguments, the light packages import no heavy extra, the plant's C knows nothing of
the task, and both envs take one step path.

One walker (:func:`_imports`) reads every module's imports, the lazy ones inside functions
included; the rules are parametrised over the modules. The C sources are read by their
``#include`` lines (:func:`_includes`).
"""

import ast
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "mt_gym"

#: Layer of each unit (top-level module or package of mt_gym), bottom first: a module may import
#: its own unit and units of a lower layer only (imports run downwards, STYLE.md).
LAYERS = [
    {"checks", "ids", "outputs", "portable", "record_paths"},
    {"plant"},
    {"task"},
    {"variants", "controllers"},
    {"evaluation"},
    {"cost"},
    {"envs"},
    {"analysis", "optimal", "jax"},
    {"benchmark"},
    {"rl"},
    {"sweep", "speed"},
    {"cli"},
]
RANK = {unit: k for k, layer in enumerate(LAYERS) for unit in layer}
MODULES = sorted(p for p in ROOT.rglob("*.py") if p != ROOT / "__init__.py")
GYM_FREE = ("plant", "controllers", "analysis", "variants", "task", "cost", "checks", "outputs",
            "ids", "portable", "record_paths")


def _name(path: pathlib.Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: pathlib.Path):
    """``(module name, line)`` of every import in ``path`` (in functions and TYPE_CHECKING
    blocks too), relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _name(path).split(".") if path.name == "__init__.py" else _name(path).split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from ((a.name, node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for a in node.names:  # ``from . import x``: x may be a module
                sub = f"{base}.{a.name}"
                yield (sub if _is_module(sub) else base), node.lineno


def _extensions() -> set[str]:
    """The compiled modules that setup.py declares (``Extension("mt_gym....", ...)``)."""
    tree = ast.parse((ROOT.parent / "setup.py").read_text(encoding="utf-8"))
    return {node.args[0].value for node in ast.walk(tree)
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Extension"
            and node.args and isinstance(node.args[0], ast.Constant)}


EXTENSIONS = _extensions()


def _is_module(name: str) -> bool:
    path = ROOT.parent.joinpath(*name.split("."))
    return (path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()
            or name in EXTENSIONS)


def _unit(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "mt_gym" and len(parts) > 1 else None


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _name(p))
def test_imports_run_downwards(path):
    own = _unit(_name(path))
    assert own in RANK, f"{own} has no layer in LAYERS"
    for module, line in _imports(path):
        unit = _unit(module)
        if unit is None:
            continue
        assert _is_module(module), f"{_name(path)}:{line} imports {module}, which does not exist"
        if unit == own:
            continue
        assert RANK.get(unit, -1) < RANK[own], (
            f"{_name(path)}:{line} imports {module} ({unit} is not below {own})")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _name(p))
def test_layer_rules(path):
    name, heavy = _name(path), set()
    tops = {m.split(".")[0] for m, _ in _imports(path)}
    if _unit(name) in GYM_FREE:
        heavy |= {"gymnasium", "gym"}
    if _unit(name) != "cli":  # the libraries take config objects; only the CLI parses
        heavy |= {"argparse"}
    if _unit(name) == "benchmark":  # agents come in through the hook, not by loading models
        heavy |= {"torch", "stable_baselines3", "yaml"}
    if _unit(name) != "jax":  # JAX is the jax extra's, and only mt_gym.jax may import it
        heavy |= {"jax", "jaxlib", "optax", "flax", "gymnax"}
    assert not tops & heavy, f"{name} imports {sorted(tops & heavy)}"
    if _unit(name) == "analysis":  # maths without I/O: the commands write what it returns
        bad = ({m for m, _ in _imports(path)} & {"mt_gym.outputs"}) | (tops & {"matplotlib"})
        assert not bad, f"{name} imports {sorted(bad)}"
        calls = {node.func.id if isinstance(node.func, ast.Name) else node.func.attr
                 for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                 if isinstance(node, ast.Call) and isinstance(node.func, (ast.Name, ast.Attribute))}
        writes = calls & {"open", "print", "write_text", "write_bytes", "savefig", "mkdir", "save"}
        assert not writes, f"{name} calls {sorted(writes)}"
    if _unit(name) == "rl":  # rl trains and loads; scoring and reports are the benchmark's
        bad = {m for m, _ in _imports(path)} & {"mt_gym.benchmark.report",
                                                "mt_gym.benchmark.metrics", "matplotlib"}
        assert not bad, f"{name} imports {sorted(bad)}"


def test_no_import_circles():
    """Not even through a lazy or a TYPE_CHECKING import (a report never imports its runner);
    the root facade ``mt_gym``, which re-exports from below, is left out."""
    graph = {_name(p): {m for m, _ in _imports(p)
                        if m.startswith("mt_gym.") and m != _name(p)} for p in MODULES}
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                raise AssertionError("import circle: " + " -> ".join(cycle))
            if nxt in graph and nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])


@pytest.mark.parametrize(("code", "absent"), [
    ("import mt_gym, mt_gym.envs, mt_gym.controllers",
     {"torch", "stable_baselines3", "control", "cvxpy", "casadi", "matplotlib", "pygame", "yaml",
      "jax", "optax"}),
    ("import mt_gym.benchmark, mt_gym.benchmark.robustness, mt_gym.benchmark.certify",
     {"torch", "stable_baselines3", "jax", "optax"}),
    ("import mt_gym.cli, mt_gym.cli.benchmark, mt_gym.cli.robustness, mt_gym.cli.certify",
     {"torch", "jax"}),
    ("import mt_gym.rl, mt_gym.analysis, mt_gym.optimal, mt_gym.sweep", {"jax", "optax"}),
])
def test_light_imports_stay_light(code, absent):
    loaded = "set(m.split('.')[0] for m in sys.modules)"
    probe = f"import sys; {code}; print(sorted(set({sorted(absent)!r}) & {loaded}))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_lazy_load_agent_and_curated_api():
    import mt_gym

    assert set(mt_gym.__all__) >= {"ENV_IDS", "rollout", "BenchmarkCost", "benchmark_cases",
                                   "SwitchedTanhPD", "SwitchedLQR", "load_agent"}
    code = "import sys, mt_gym; mt_gym.load_agent; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"  # lazily imported, and loading imports torch only
    with pytest.raises(AttributeError, match="no attribute"):
        mt_gym.not_a_name  # noqa: B018


def test_replace_marked_block_replaces_and_refuses_a_file_without_markers(tmp_path):
    from mt_gym.outputs import replace_marked_block

    doc = tmp_path / "doc.md"
    doc.write_text("head\n<!-- x:start -->\nold\n<!-- x:end -->\ntail\n")
    replace_marked_block(doc, "x", "new")
    assert doc.read_text() == "head\n<!-- x:start -->\nnew\n<!-- x:end -->\ntail\n"
    with pytest.raises(ValueError, match="y:start"):
        replace_marked_block(doc, "y", "other")
    assert doc.read_text() == "head\n<!-- x:start -->\nnew\n<!-- x:end -->\ntail\n"
    with pytest.raises(FileNotFoundError):
        replace_marked_block(tmp_path / "new.md", "z", "only")


def test_every_flag_has_help_from_its_docstring():
    import dataclasses

    from mt_gym.benchmark import BenchmarkConfig
    from mt_gym.benchmark.certify import CertifyConfig
    from mt_gym.benchmark.robustness import RobustnessConfig
    from mt_gym.cli.args import attribute_docs
    from mt_gym.cli.bench_env import BenchEnvFlags
    from mt_gym.cli.demo import DemoConfig
    from mt_gym.cli.reproduce import ReproduceConfig
    from mt_gym.cli.sweep import SweepFlags
    from mt_gym.rl.training import TrainConfig

    for cls in (BenchmarkConfig, RobustnessConfig, CertifyConfig, TrainConfig, SweepFlags,
                DemoConfig, BenchEnvFlags, ReproduceConfig):
        docs = attribute_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if f.init and not docs.get(f.name)]
        assert not missing, f"{cls.__name__}: no docstring for {missing}"


C_SOURCES = sorted(p for p in ROOT.rglob("*") if p.suffix in (".c", ".h"))


def _includes(path: pathlib.Path) -> list[pathlib.Path]:
    """The files that the quoted ``#include`` lines of ``path`` name, resolved as the compiler
    does (next to ``path`` first, then the include folders of setup.py: ``mt_gym``)."""
    found = []
    for name in re.findall(r'^\s*#\s*include\s+"([^"]+)"', path.read_text(encoding="utf-8"), re.M):
        for folder in (path.parent, ROOT):
            if (folder / name).is_file():
                found.append((folder / name).resolve())
                break
        else:
            raise AssertionError(f"{path.relative_to(ROOT)} includes {name}, which is not found")
    return found


def _code(path: pathlib.Path) -> str:
    """``path``'s C without its comments."""
    text = re.sub(r"/\*.*?\*/", " ", path.read_text(encoding="utf-8"), flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def test_the_c_sources_are_found_and_each_is_built():
    names = {p.relative_to(ROOT).as_posix() for p in C_SOURCES}
    assert {"plant/_kernel.c", "plant/_kernel_core.h", "envs/_kernel/task.c",
            "envs/_kernel/task_core.h", "_speed_loop.c"} <= names
    setup = (ROOT.parent / "setup.py").read_text(encoding="utf-8")
    for path in C_SOURCES:
        if path.suffix == ".c":
            assert f"mt_gym/{path.relative_to(ROOT).as_posix()}" in setup, path


@pytest.mark.parametrize("path", [p for p in C_SOURCES if p.parent == ROOT / "plant"],
                         ids=lambda p: p.name)
def test_the_plants_c_includes_nothing_of_the_task(path):
    """The plant advances the plant: its C includes only its own files (and system headers),
    and names nothing of rewards, episodes or observations."""
    for included in _includes(path):
        assert included.parent == (ROOT / "plant").resolve(), (
            f"plant/{path.name} includes {included.relative_to(ROOT.resolve())}")
    words = re.findall(r"\b(reward|terminat\w*|truncat\w*|obs\w*|restart|episode\w*|sin\w*|"
                       r"T_\w+|task_\w+)\b", _code(path))
    assert not words, f"plant/{path.name} names {sorted(set(words))}"


@pytest.mark.parametrize("path", [p for p in C_SOURCES if p.parent != ROOT / "plant"],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_c_above_the_plant_includes_downwards(path):
    """The envs' C builds on the plant's; the speed loop (the benchmark's) on the envs'. None
    includes a file of a layer above its own."""
    rank = {"plant": RANK["plant"], "envs": RANK["envs"], "_speed_loop.c": RANK["speed"]}

    def layer(p: pathlib.Path) -> int:
        return rank[p.resolve().relative_to(ROOT.resolve()).parts[0]]

    for included in _includes(path):
        assert layer(included) <= layer(path), f"{path.relative_to(ROOT)} includes {included}"


def test_the_task_loop_is_written_once_in_the_envs_c():
    """The task's per-column step, its block loop and the tracking sinusoids are defined in
    one file, the envs' ``task_core.h``; the modules that run them include it."""
    for name in ("task_column", "task_block", "kernel_sincos", "clip01"):
        defined = [p for p in C_SOURCES
                   if re.search(rf"^KERNEL_INLINE [^;]*\b{name}\(", _code(p), re.M)]
        assert [p.relative_to(ROOT).as_posix() for p in defined] == ["envs/_kernel/task_core.h"]
    core = (ROOT / "envs" / "_kernel" / "task_core.h").resolve()
    for user in (ROOT / "envs" / "_kernel" / "task.c", ROOT / "_speed_loop.c"):
        assert core in _includes(user)


def test_both_envs_take_the_one_step_path():
    """The single and the vector env build their step from :class:`mt_gym.envs.columns.Columns`
    and call nothing of the physics or the task themselves: the steppers (numpy, compiled,
    variants) live in ``columns.py`` only, and only it calls the compiled task step."""
    names = {"advance_columns", "task_step", "cost_terms", "TerminalRegion", "exact_step",
             "CompiledTask", "NumpyTask", "VariantTask", "VariantBatch", "make_stepper"}
    for env in ("agonist_antagonist.py", "vector.py"):
        tree = ast.parse((ROOT / "envs" / env).read_text(encoding="utf-8"))
        used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} | {
            n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)} | {
            a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
        assert "Columns" in used, env
        assert not used & names, f"{env} uses {sorted(used & names)}"
        steps = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                 and isinstance(n.func, ast.Attribute) and n.func.attr == "step"
                 and "columns" in ast.unparse(n.func.value)]
        assert len(steps) == 1, f"{env}: {len(steps)} calls of the columns' step"
    for path in (ROOT / "envs").glob("*.py"):
        text = path.read_text(encoding="utf-8")
        if path.name != "columns.py":
            assert ".task_step(" not in text and "class NumpyTask" not in text, path.name
