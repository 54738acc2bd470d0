"""Writing results: atomically (text, figures, any file), and into marked blocks of generated
Markdown (the one writer of ``<!-- name:start -->`` ... ``<!-- name:end -->`` blocks)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["replace_marked_block", "write_text_atomic"]


def atomic_path(path: str | Path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temporary name beside ``path``, then move it onto ``path``, so
    the file appears complete or not at all.

    Parameters
    ----------
    path : str or Path
        Destination; its folder is created if needed.
    write : callable
        Writes the whole file to the temporary path it is given.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make shared results unreadable
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    atomic_path(path, write)


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> None:
    """A matplotlib figure as a PNG at ``path``, atomically."""
    atomic_path(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def write_json_and_markdown(out_dir: str | Path, stem: str, result: Any, markdown: str,
                            docs: str | Path = "", section: str = "") -> None:
    """``{out_dir}/{stem}.json`` (``result``) and ``{out_dir}/{stem}.md`` (``markdown``),
    atomically, and ``markdown`` into the marked ``section`` of the file ``docs`` (appended if
    the markers are missing; ``docs`` '' skips it)."""
    import json

    out = Path(out_dir)
    write_text_atomic(out / f"{stem}.json", json.dumps(result, indent=1) + "\n")
    write_text_atomic(out / f"{stem}.md", markdown)
    if docs:
        replace_marked_block(Path(docs), section or stem, markdown, append=True)


def replace_marked_block(path: str | Path, name: str, block: str, append: bool = False) -> None:
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->`` in ``path``.

    Parameters
    ----------
    path : str or Path
    name : str
        Name in the markers.
    block : str
        New text between them.
    append : bool
        If the markers (or the file) are missing, append the marked block instead of failing.

    Raises
    ------
    ValueError
        If the file lacks the markers and ``append`` is False.
    """
    path = Path(path)
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = "" if append and not path.exists() else path.read_text(encoding="utf-8")
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        if not append:
            raise ValueError(f"{path} lacks the markers {start} ... {end}")
        text = (text.rstrip() + "\n\n" if text.strip() else "") + f"{start}\n{end}\n"
        i, j = text.find(start), text.find(end)
    write_text_atomic(path, text[: i + len(start)] + "\n" + block.strip() + "\n" + text[j:])
