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


# -- the public surface (docs/guide/layout.md, "The public surface") -----------------------------
#
# A package's ``__init__`` lists exactly what it re-exports from its own modules (and the few
# names it defines); a module lists exactly the names used outside its unit (another unit of
# mt_gym, baselines/, tests/, the docs, or its package's ``__init__``); every entry exists and
# is documented; every module has an ``__all__``.

REPO = ROOT.parent
ALL_MODULES = sorted(ROOT.rglob("*.py"))
#: Public although nothing outside their unit names them yet: the types of public signatures.
PUBLIC_BY_SIGNATURE = {
    "mt_gym.analysis.stability": {"GainsLike"},  # the gains parameter of the analysis functions
    "mt_gym.rl.checkpoint": {"CheckpointError"},  # what a corrupt or partial checkpoint raises
}
_REF = re.compile(r"mt_gym(?:\.\w+)+(?::\w+)?")


def _tree(path: pathlib.Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"))


def _all(tree: ast.Module) -> list[str] | None:
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return [e.value for e in node.value.elts]
    return None


ALL = {_name(p): _all(_tree(p)) for p in ALL_MODULES}
PACKAGES = {_name(p) for p in ALL_MODULES if p.name == "__init__.py"}


def _unit_of(module: str) -> str:
    return ".".join(module.split(".")[:2])


def _owner(chain: list[str]) -> tuple[str, str] | None:
    """``(module, name)`` for a dotted reference ``mt_gym.a.b.name...`` to a name the module
    has: the longest module prefix and the name after it (None for a module, or no name)."""
    import importlib

    for i in range(len(chain) - 1, 0, -1):
        module = ".".join(chain[:i])
        if module in ALL:
            if _is_module(f"{module}.{chain[i]}") \
                    or not hasattr(importlib.import_module(module), chain[i]):
                return None
            return module, chain[i]
    return None


def _code_uses(tree: ast.AST, package: list[str]):
    """``(module, name, imported)`` for each name of an mt_gym module that ``tree`` imports
    (``from m import name``) or reads as an attribute of an imported module (``m.name``)."""
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base.split(".")[0] != "mt_gym":
                continue
            for a in node.names:
                if _is_module(f"{base}.{a.name}"):
                    aliases[a.asname or a.name] = f"{base}.{a.name}"
                elif base in ALL:
                    yield base, a.name, True
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "mt_gym":
                    aliases[a.asname or "mt_gym"] = a.name if a.asname else "mt_gym"
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            for m in _REF.finditer(node.value):  # entry points, wrapper names, module paths
                found = _owner(m.group(0).replace(":", ".").split("."))
                if found:
                    yield *found, False
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            chain, inner = [], node
            while isinstance(inner, ast.Attribute):
                chain.append(inner.attr)
                inner = inner.value
            if isinstance(inner, ast.Name) and inner.id in aliases:
                found = _owner(aliases[inner.id].split(".") + chain[::-1])
                if found:
                    yield *found, False


def _users():
    """``(user, module, name, imported)`` over the package, baselines/, tests/ and the docs;
    ``user`` is a module name, or a path outside the package."""
    for path in ALL_MODULES:
        package = _name(path).split(".") if path.name == "__init__.py" else _name(path).split(".")[:-1]
        for use in _code_uses(_tree(path), package):
            yield _name(path), *use
    outside = [p for d in ("baselines", "tests", "docs", "agents") for p in (REPO / d).rglob("*")]
    outside += [REPO / "conftest.py", *REPO.glob("*.md"), *REPO.glob("*.toml"),
                *(REPO / "results").rglob("*.md")]
    for path in sorted(p for p in outside if p.is_file()):
        user = str(path.relative_to(REPO))
        if path.suffix == ".py":
            yield from ((user, *use) for use in _code_uses(_tree(path), ["mt_gym"]))
        elif path.suffix in (".md", ".yml", ".yaml", ".toml"):
            text = path.read_text(encoding="utf-8")
            for m in _REF.finditer(text):
                found = _owner(m.group(0).replace(":", ".").split("."))
                if found:
                    yield user, *found, False
            for block in re.findall(r"```(?:python|py|pycon)?\n(.*?)```", text, re.S):
                code = "\n".join(line[4:] if line.startswith((">>> ", "... ")) else line
                                 for line in block.splitlines())
                try:
                    tree = ast.parse(code)
                except SyntaxError:
                    continue
                yield from ((user, *use) for use in _code_uses(tree, ["mt_gym"]))


USES = list(_users())


def _outside(user: str, module: str) -> bool:
    """Whether ``user`` lies outside ``module``'s unit, or is one of its packages' ``__init__``."""
    if user not in ALL:
        return True
    return _unit_of(user) != _unit_of(module) or (user in PACKAGES and module.startswith(user + "."))


@pytest.mark.parametrize("path", ALL_MODULES, ids=lambda p: _name(p))
def test_every_module_has_all(path):
    assert ALL[_name(path)] is not None, f"{_name(path)} has no __all__"


def _documented(module: str, name: str) -> bool:
    """A docstring, or for a constant a ``#:`` comment above its assignment or a docstring
    below it, in the module that assigns it."""
    import importlib
    import inspect

    obj = getattr(importlib.import_module(module), name)
    if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj) \
            or hasattr(obj, "__wrapped__"):
        return bool((obj.__doc__ or "").strip())
    source = importlib.import_module(module).__file__
    tree = _tree(pathlib.Path(source))
    lines = pathlib.Path(source).read_text(encoding="utf-8").splitlines()
    for i, node in enumerate(tree.body):
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        names = {e.id for t in targets for e in (t.elts if isinstance(t, ast.Tuple) else [t])
                 if isinstance(e, ast.Name)}
        if name in names:
            after = tree.body[i + 1] if i + 1 < len(tree.body) else None
            return lines[node.lineno - 2].lstrip().startswith("#:") or (
                isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str))
        if isinstance(node, ast.ImportFrom) and any((a.asname or a.name) == name for a in node.names):
            base = ".".join([*module.split(".")[: len(module.split(".")) - node.level + (
                module in PACKAGES)], node.module or ""]).strip(".") if node.level else node.module
            return _documented(base, name)
    return False


@pytest.mark.parametrize("path", ALL_MODULES, ids=lambda p: _name(p))
def test_every_name_in_all_exists_and_is_documented(path):
    import importlib

    module = _name(path)
    names = ALL[module] or []
    if not names:  # nothing to look up (and mt_gym.cli.__main__ runs the command on import)
        return
    imported = importlib.import_module(module)
    missing = [n for n in names if not hasattr(imported, n)]
    assert not missing, f"{module}.__all__ names {missing}, which it lacks"
    undocumented = [n for n in names if not n.startswith("__") and not _documented(module, n)]
    assert not undocumented, f"{module}: no docstring (or #: comment) for {undocumented}"


def test_names_imported_across_units_are_in_all():
    """Tests may import a ``_`` name (white-box); nothing else outside the unit may."""
    wrong = sorted({f"{m}.{n} (by {u})" for u, m, n, imported in USES
                    if _outside(u, m) and n not in (ALL[m] or []) and not n.startswith("__")
                    and not (n.startswith("_") and u.startswith("tests/"))
                    and (imported or not n.startswith("_"))})
    assert not wrong, "names used outside their unit but not in __all__: " + ", ".join(wrong)


def test_all_lists_only_names_used_outside_the_unit():
    from mt_gym.cli import SUBCOMMANDS

    used = {(m, n) for u, m, n, _ in USES if _outside(u, m)}
    used |= {(module, "main") for module, _ in SUBCOMMANDS.values()}
    used |= {(m, n) for m, names in PUBLIC_BY_SIGNATURE.items() for n in names}
    inside = sorted(f"{m}.{n}" for m, names in ALL.items() if m not in PACKAGES
                    for n in names or [] if (m, n) not in used)
    assert not inside, ("in __all__ but used only inside their unit (leave them out, or "
                        "prefix _): " + ", ".join(inside))


@pytest.mark.parametrize("package", sorted(PACKAGES), ids=str)
def test_package_all_is_what_it_reexports(package):
    """A package's ``__all__`` is the public names its ``__init__`` binds: re-exported from
    its own modules (relative imports only) or defined there (a lazy ``__getattr__`` name
    included)."""
    path = ROOT.parent.joinpath(*package.split("."), "__init__.py")
    tree = _tree(path)
    read = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    own, reexported, foreign, defined = set(), set(), [], set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            for a in node.names:
                name = a.asname or a.name
                if name.startswith("_"):
                    continue
                if node.level == 1 and node.module:  # from .module import name
                    own.add(name)
                    if name not in read:  # imported for nobody here: a re-export
                        reexported.add(name)
                else:
                    foreign.append(name)
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
            defined.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            defined |= {t.id for t in targets if isinstance(t, ast.Name) and not t.id.startswith("_")}
    defined -= {"__all__", "__version__"}
    listed = set(ALL[package] or []) - {"__version__"}
    lazy = {n for n in listed - own - defined
            if any(isinstance(c, ast.Constant) and c.value == n for f in tree.body
                   if isinstance(f, ast.FunctionDef) and f.name == "__getattr__" for c in ast.walk(f))}
    assert not set(foreign) & listed, (
        f"{package} lists {sorted(set(foreign) & listed)}, not from its own modules")
    assert listed <= own | defined | lazy, f"{package} lists {sorted(listed - own - defined - lazy)}, " \
        "which it does not bind"
    assert reexported | defined <= listed, (
        f"{package}: __all__ lacks {sorted((reexported | defined) - listed)}")
