"""MkDocs hooks of the mt_gym site (``hooks:`` in ``mkdocs.yml``): the pages that must not drift
from the code are generated at build time, and the files the commands write are included as
they are.

* **Env cards**: one page ``envs/{id}.md`` per id of :data:`gymnasium.registry` whose entry point
  lies in ``mt_gym``, from its registration, the spaces of the env it makes and the docstring of
  its env class (Description, spaces, Rewards, Starting State, Episode End, Arguments, Version
  History). A newly registered id gets its page and its place in the navigation.
* **API reference**: one page ``api/{unit}.md`` per unit of the package (a top-level module or
  subpackage), with a mkdocstrings ``:::`` entry for it and each public submodule.
* **Includes**: a line ``<!-- include: PATH -->`` (or ``<!-- include: PATH#NAME -->`` for the
  marked block ``<!-- NAME:start -->`` ... ``<!-- NAME:end -->`` of that file) is replaced by
  the file's text, ``PATH`` relative to the page's own file. The links of the included text are
  rewritten to stay correct, and the repository files a page links to outside ``docs/`` (the
  figures and tables under ``results/``, the agents' files) are added to the site under
  ``repo/``, so the pages may link to them by their real relative paths (which also work when
  the Markdown is read on its own).
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import posixpath
import re
from pathlib import Path, PurePosixPath
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: Where the repository's files outside ``docs/`` go in the site.
REPO_PREFIX = "repo"
#: Navigation sections the hook fills: title -> the generated pages' folder.
GENERATED_SECTIONS = {"Environments": "envs", "API reference": "api"}

INCLUDE = re.compile(r"^<!-- include: (?P<path>[^#\s]+)(?:#(?P<block>[\w-]+))? -->[ \t]*$", re.M)
# inline links and images: ](target) or ](target "title")
LINK = re.compile(r"(?P<head>\]\()(?P<target>[^)\s]+)(?P<tail>(?:\s+\"[^\"]*\")?\))")
FENCE = re.compile(r"^(```|~~~)")


# -- the ids and their cards ----------------------------------------------------------------------

def env_ids() -> list[str]:
    """Every registered id whose entry point lies in ``mt_gym``, in registration order."""
    import gymnasium

    importlib.import_module("mt_gym")
    return [env_id for env_id, spec in gymnasium.registry.items()
            if _module_of(spec.entry_point) == "mt_gym"]


def _module_of(entry_point: Any) -> str:
    name = entry_point if isinstance(entry_point, str) else getattr(entry_point, "__module__", "")
    return name.split(":")[0].split(".")[0]


def _space(space: Any) -> str:
    import numpy as np

    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None:
        return f"`{space}`"
    bounds = ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(np.ravel(low), np.ravel(high), strict=True))
    return f"`Box(shape={space.shape}, dtype={space.dtype})`, bounds per entry {bounds}"


def env_card(env_id: str) -> str:
    """The page of one registered id: registration, spaces, and the env class's manual."""
    import inspect

    import gymnasium

    importlib.import_module("mt_gym")  # registers the ids
    spec = gymnasium.spec(env_id)
    env = gymnasium.make(env_id)
    try:
        cls = type(env.unwrapped)
        doc = inspect.getdoc(cls) or ""
        config = env.unwrapped.config
        rows = [
            ("id", f"`{env_id}` (also `mt_gym:{env_id}`)"),
            ("make", f'`gymnasium.make("{env_id}")`, '
                     f'`gymnasium.make_vec("{env_id}", num_envs=N)`'),
            ("env class", f"[`{cls.__module__}.{cls.__qualname__}`](../api/envs.md)"),
            ("entry point", f"`{spec.entry_point}`"),
            ("vector entry point", f"`{spec.vector_entry_point}`"),
            ("registration kwargs", f"`{spec.kwargs}`" if spec.kwargs else "none (the defaults)"),
            ("episode length", f"{env.spec.max_episode_steps} steps "
                               f"({config.horizon:g} s at {config.control_dt * 1e3:g} ms)"),
            ("action space", _space(env.action_space)),
            ("observation space", _space(env.observation_space)),
        ]
    finally:
        env.close()
    table = "\n".join(["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)])
    return (f"# {env_id}\n\n"
            "Generated at build time from the registration in `gymnasium.registry` and the "
            f"docstring of `{cls.__qualname__}`; the variants' arguments of the registration "
            "above are applied on top of the class's defaults.\n\n"
            f"{table}\n\n{doc}\n")


def envs_index(ids: list[str]) -> str:
    rows = [f"| [`{i}`]({i}.md) | `{__import__('gymnasium').spec(i).kwargs or {}}` |" for i in ids]
    return ("# Environments\n\n"
            "Every id registered by `import mt_gym` (or by the `mt_gym:` prefix of an id), one "
            "card each, generated from the registry and the env docstrings at build time.\n\n"
            "| id | registration kwargs |\n|---|---|\n" + "\n".join(rows) + "\n")


# -- the API reference ----------------------------------------------------------------------------

def api_units() -> dict[str, list[str]]:
    """Unit name -> the public modules it documents (the unit first), for every top-level module
    and subpackage of ``mt_gym``; names starting with ``_`` are private."""
    import mt_gym

    units: dict[str, list[str]] = {"mt_gym": ["mt_gym"]}
    for info in pkgutil.iter_modules(mt_gym.__path__):
        if info.name.startswith("_"):
            continue
        name = f"mt_gym.{info.name}"
        modules = [name]
        if info.ispkg:
            package = importlib.import_module(name)
            modules += [m.name for m in pkgutil.walk_packages(package.__path__, prefix=f"{name}.")
                        if not any(p.startswith("_") for p in m.name.split("."))]
        units[info.name] = modules
    return units


def own_members(package: str) -> list[str]:
    """The public names that ``package`` defines itself, not those it re-exports from its
    submodules (those are documented once, in their module's entry)."""
    module = importlib.import_module(package)
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    return [n for n in names if getattr(getattr(module, n, None), "__module__", package) == package
            and not isinstance(getattr(module, n, None), type(module))]


def api_page(unit: str, modules: list[str]) -> str:
    """The API page of one unit: its package's docstring (the top level with the curated names
    it re-exports), then every public submodule."""
    title = "mt_gym" if unit == "mt_gym" else f"mt_gym.{unit}"
    parts = [f"# `{title}`\n", "Generated from the docstrings (numpydoc) by mkdocstrings.\n"]
    for module in modules:
        options = ["      show_submodules: false"]
        if len(modules) > 1 and module == modules[0]:
            own = own_members(module)
            options.append(f"      members: {own!r}" if own else "      members: false")
        parts.append(f"::: {module}\n    options:\n" + "\n".join(options) + "\n")
    return "\n".join(parts)


# -- includes and links ---------------------------------------------------------------------------

def marked_block(text: str, name: str, path: Path) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"{path} lacks the markers {start} ... {end}")
    return text[i + len(start): j].strip("\n")


def _outside_fences(text: str, edit) -> str:
    """``edit`` applied to the text outside fenced code blocks."""
    out, chunk, fenced = [], [], False
    for line in text.splitlines(keepends=True):
        if FENCE.match(line.strip()):
            if not fenced:
                out.append(edit("".join(chunk)))
                chunk = []
            else:
                out.append("".join(chunk))
                chunk = []
            fenced = not fenced
            out.append(line)
            continue
        chunk.append(line)
    out.append("".join(chunk) if fenced else edit("".join(chunk)))
    return "".join(out)


def _is_local(target: str) -> bool:
    return not (re.match(r"^[a-zA-Z][\w+.-]*:", target) or target.startswith(("#", "/")))


def rebase_links(text: str, source: Path, page: Path) -> str:
    """The relative links of ``text``, written for the file ``source``, made relative to the
    file ``page`` (both real paths)."""
    if source.parent == page.parent:
        return text

    def fix(m: re.Match[str]) -> str:
        target = m["target"]
        if not _is_local(target):
            return m.group(0)
        path, _, anchor = target.partition("#")
        new = os.path.relpath(source.parent / path, page.parent).replace(os.sep, "/") if path else ""
        return f"{m['head']}{new}{'#' + anchor if anchor else ''}{m['tail']}"

    return _outside_fences(text, lambda chunk: LINK.sub(fix, chunk))


def expand_includes(text: str, page: Path, depth: int = 0) -> str:
    """Replace each include line of ``text`` (the content of the real file ``page``) by the
    included file or marked block, its links rebased onto ``page``."""
    if depth > 5:
        raise ValueError(f"{page}: includes nested more than 5 deep")

    def include(m: re.Match[str]) -> str:
        path = (page.parent / m["path"]).resolve()
        if not path.is_file():
            raise FileNotFoundError(f"{page}: included file {m['path']} does not exist")
        body = path.read_text(encoding="utf-8")
        if m["block"]:
            body = marked_block(body, m["block"], path)
        body = expand_includes(body, path, depth + 1)
        return rebase_links(body, path, page).strip("\n")

    return INCLUDE.sub(include, text)


def site_uri(path: Path) -> str | None:
    """The site's source URI of a real file: its place under ``docs/``, or under ``repo/`` for
    another file of the repository; None outside the repository."""
    path = path.resolve()
    for base, prefix in ((DOCS, ""), (ROOT, REPO_PREFIX)):
        try:
            rel = PurePosixPath(path.relative_to(base).as_posix())
        except ValueError:
            continue
        return str(PurePosixPath(prefix) / rel) if prefix else str(rel)
    return None


def local_targets(text: str, page: Path) -> list[Path]:
    """The existing files that the relative links of ``text`` (in the real file ``page``) name."""
    found: list[Path] = []

    def collect(chunk: str) -> str:
        for m in LINK.finditer(chunk):
            target = m["target"].partition("#")[0]
            if target and _is_local(target) and (page.parent / target).is_file():
                found.append((page.parent / target).resolve())
        return chunk

    _outside_fences(text, collect)
    return found


def site_links(text: str, page: Path, page_uri: str) -> str:
    """The relative links of ``text`` (real file ``page``) pointed at the site's copies: a page
    under ``repo/`` or a page that links there gets paths between site URIs."""

    def fix(m: re.Match[str]) -> str:
        target = m["target"]
        path, _, anchor = target.partition("#")
        if not (path and _is_local(target)) or not (page.parent / path).exists():
            return m.group(0)
        uri = site_uri(page.parent / path)
        if uri is None:
            return m.group(0)
        new = posixpath.relpath(uri, posixpath.dirname(page_uri) or ".")
        return f"{m['head']}{new}{'#' + anchor if anchor else ''}{m['tail']}"

    return _outside_fences(text, lambda chunk: LINK.sub(fix, chunk))


# -- the hooks ------------------------------------------------------------------------------------

_REAL: dict[str, Path] = {}  # site source URI -> real file, for every page


def on_config(config: Any) -> Any:
    """Fill the generated navigation sections (an env card per id, an API page per unit)."""
    generated = {"envs": [{i: f"envs/{i}.md"} for i in env_ids()],
                 "api": [{u if u != "mt_gym" else "mt_gym (top level)": f"api/{u}.md"}
                         for u in api_units()]}
    for item in config["nav"] or []:
        if isinstance(item, dict):
            for title, children in item.items():
                if title in GENERATED_SECTIONS and isinstance(children, list):
                    children.extend(generated[GENERATED_SECTIONS[title]])
    return config


def on_files(files: Any, config: Any) -> Any:
    """Add the generated pages, and the repository files that pages link to outside ``docs/``
    (Markdown ones become pages, and their own links are followed)."""
    from mkdocs.structure.files import File

    ids = env_ids()
    generated = {"envs/index.md": envs_index(ids),
                 **{f"envs/{i}.md": env_card(i) for i in ids},
                 **{f"api/{u}.md": api_page(u, m) for u, m in api_units().items()}}
    for uri, content in generated.items():
        files.append(File.generated(config, uri, content=content))
        _REAL[uri] = DOCS / uri
    pending = [(DOCS / f.src_uri) for f in files.documentation_pages() if f.abs_src_path]
    seen = {p.resolve() for p in pending}
    for f in files.documentation_pages():
        _REAL.setdefault(f.src_uri, DOCS / f.src_uri)
    while pending:
        page = pending.pop()
        text = expand_includes(page.read_text(encoding="utf-8"), page)
        for target in local_targets(text, page):
            uri = site_uri(target)
            if target in seen or uri is None or not uri.startswith(REPO_PREFIX + "/"):
                continue
            seen.add(target)
            files.append(File.generated(config, uri, abs_src_path=str(target)))
            _REAL[uri] = target
            if target.suffix == ".md":
                pending.append(target)
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Expand the includes and point the links at the site's copies."""
    uri = page.file.src_uri
    real = _REAL.get(uri, DOCS / uri)
    text = expand_includes(markdown, real)
    return site_links(text, real, uri)
