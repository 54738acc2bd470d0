"""Writing results: atomically (text, figures, any file, whole folders), into marked blocks of
generated Markdown (the one writer of ``<!-- name:start -->`` ... ``<!-- name:end -->``
blocks), into folders created exclusively, and under a lock where several processes may write
one set of outputs.

Every command writes by default under :data:`RESULTS_ROOT` in the current folder, never into
the committed ``results/``, ``agents/`` or the README: that takes an explicit flag. The flags
are the same for every command (:class:`OutputOptions`, :class:`ReportOptions`):
``--out-dir DIR``, ``--overwrite`` (outputs already there are refused without it) and
``--update-readme FILE``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["RESULTS_ROOT", "OutputOptions", "ReportOptions", "readme_option",
           "replace_marked_block", "write_text_atomic", "replace_folder", "make_unique_dir",
           "locked", "atomic_path", "file_digest", "save_figure", "write_json_and_markdown"]

#: The folder (relative to the current one) under which every command writes by default.
RESULTS_ROOT = "mt_gym-results"


@dataclass
class OutputOptions:
    """Where a command writes and whether it may replace what is there: the output flags every
    command shares (its config inherits them and sets its own default ``out_dir``, under
    :data:`RESULTS_ROOT`, never a committed folder)."""

    out_dir: str = RESULTS_ROOT
    """output folder"""
    overwrite: bool = False
    """replace the outputs out_dir already holds (refused without it)"""

    def existing(self, names: tuple[str, ...] | list[str]) -> list[str]:
        """Those of the outputs ``names`` (relative to :attr:`out_dir`) that already exist."""
        return [name for name in names if (Path(self.out_dir) / name).exists()]

    def refuse_existing(self, names: tuple[str, ...] | list[str]) -> None:
        """Raise ``ValueError`` naming the flag if :attr:`out_dir` holds any of ``names`` and
        :attr:`overwrite` is false; called before any work, so a refused run costs nothing."""
        existing = self.existing(names)
        if existing and not self.overwrite:
            raise ValueError(f"out_dir {self.out_dir} already holds {', '.join(existing)}; "
                                  "pass --overwrite to replace them, or another --out-dir")


def readme_option() -> Any:
    """The field ``update_readme`` (a command that says more of its block redefines it)."""
    return dataclasses.field(default="", metadata={"metavar": "FILE"})


@dataclass
class ReportOptions(OutputOptions):
    """:class:`OutputOptions` of a command that also keeps a block of a README up to date."""

    update_readme: str = readme_option()
    """README whose block of this command is rewritten with the results ('' to leave it
    alone)"""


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


def file_digest(path: str | Path) -> str:
    """The SHA-256 of the file at ``path``, in hex: what a record of written files stores, so
    that a reader can tell a file changed or cut short."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
    atomically, and ``markdown`` into the marked ``section`` of the file ``docs`` (which must
    hold the markers; ``docs`` '' skips it)."""
    import json

    out = Path(out_dir)
    write_text_atomic(out / f"{stem}.json", json.dumps(result, indent=1) + "\n")
    write_text_atomic(out / f"{stem}.md", markdown)
    if docs:
        replace_marked_block(Path(docs), section or stem, markdown)


def replace_marked_block(path: str | Path, name: str, block: str) -> None:
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->`` in ``path``.

    A file without the markers is refused rather than appended to, so that a command pointed at
    the wrong file (``--update-readme``) says so instead of growing a second copy of its block.

    Parameters
    ----------
    path : str or Path
    name : str
        Name in the markers.
    block : str
        New text between them.

    Raises
    ------
    ValueError
        If the file lacks the markers.
    """
    path = Path(path)
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = path.read_text(encoding="utf-8")
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"{path} lacks the markers {start} ... {end}: add them where the block "
                         "belongs, or point the flag at the file that has them")
    write_text_atomic(path, text[: i + len(start)] + "\n" + block.strip() + "\n" + text[j:])


def replace_folder(folder: str | Path, fill: Callable[[Path], None], overwrite: bool = False) -> Path:
    """Create ``folder`` complete or not at all: ``fill(tmp)`` writes its files into a fresh
    temporary folder beside it, which is then renamed onto ``folder``.

    Parameters
    ----------
    folder : str or Path
    fill : callable
        Writes every file of the folder into the path it is given.
    overwrite : bool
        Replace an existing ``folder`` (moved aside first, deleted once the new one is in
        place); without it an existing folder is refused.

    Raises
    ------
    FileExistsError
        If ``folder`` exists and ``overwrite`` is False (the message names the flag).
    """
    folder = Path(folder)
    if folder.exists() and not overwrite:
        raise FileExistsError(f"{folder} exists; pass --overwrite to replace it")
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".tmp"))
    old: Path | None = None
    try:
        fill(tmp)
        os.chmod(tmp, 0o777 & ~_umask())
        if folder.exists():
            old = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".old"))
            os.rmdir(old)
            os.replace(folder, old)
        os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
        if old is not None and old.exists():
            shutil.rmtree(old)
    return folder


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def make_unique_dir(parent: str | Path, stem: str) -> Path:
    """Create and return a new folder ``{parent}/{stem}__{n}``, ``n`` the current time in
    nanoseconds, raised until the name is free: ``mkdir`` without ``exist_ok`` is atomic, so two
    processes never get the same folder."""
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    import time

    n = time.time_ns()
    while True:
        path = parent / f"{stem}__{n}"
        try:
            path.mkdir()
            return path
        except FileExistsError:
            n += 1


@contextlib.contextmanager
def locked(folder: str | Path, name: str = ".lock") -> Iterator[None]:
    """Hold an exclusive advisory lock (``fcntl.flock``) on ``{folder}/{name}`` while the block
    runs, so that the outputs written in it all come from one process. Without ``fcntl``
    (Windows) the block runs unlocked."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(folder / name, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
