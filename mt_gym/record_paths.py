"""How records name paths: relative to where their command ran, never as absolute folders.

Records (a training run's ``config.yml``; an agent's ``mt_gym.yml``, ``args.yml`` and
``command.txt``; a sweep's trial records and ``sweep.json``; the summaries of the selection and
certify commands) are committed and read on other machines, where the folders of the machine
that wrote them mean nothing. The rule, the same for every record and every path in it:

**a path is named relative to the working directory of the command that wrote the record**,
so it reads as that command's own command line names it (``runs_dir: runs``). In detail
(:func:`recorded_path`):

* a path under the working directory: relative to it (``.`` for the folder itself); a
  relative path given to the command stays as given, normalised (``./runs`` -> ``runs``);
* else a file of the shipped ``agents/`` folder (:func:`shipped_agents_dir`):
  named as in the repository (``agents/hyperparams/ppo.yml``), wherever the package lies;
* else (a folder elsewhere, a temporary one say): ``{outside}/`` and its last component
  (``{outside}/runs``). Such a folder cannot be found from the record on another machine
  anyway; its name still says what it was, and the placeholder is no path anyone has.

Command lines in records are rewritten word by word with the same rule
(:func:`recorded_command`). A sweep's trials run in Ray's workers, whose working directories
are Ray's: they are given the sweep command's working directory to name paths from, so a
trial's records follow the rule as well. Readers that need a folder back (a sweep's
aggregation, a resume) do not rely on recorded paths: they find it from the layout of the
output folder they are given, or from the command line.
"""

from __future__ import annotations

import importlib.resources
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path, PurePosixPath
from typing import Any

__all__ = ["OUTSIDE", "recorded_path", "recorded_paths", "recorded_command", "current_flags",
           "shipped_agents_dir"]

#: What stands for a folder outside the working directory (shell-safe: no expansion).
OUTSIDE = "{outside}"


def _under(path: str, root: str) -> str | None:
    """``path`` relative to ``root`` (both absolute) as a POSIX path, or None when it lies
    outside; compared as given and with links resolved (``/tmp`` may be a link)."""
    for p, r in ((path, root), (os.path.realpath(path), os.path.realpath(root))):
        try:
            rel = os.path.relpath(p, r)
        except ValueError:  # another drive (Windows)
            continue
        if rel != os.pardir and not rel.startswith(os.pardir + os.sep):
            return Path(rel).as_posix()
    return None


def shipped_agents_dir() -> Path:
    """The shipped ``agents/`` folder (hyperparameter files, sweep files, trained agents):
    the package data ``mt_gym.agents`` of an installed wheel or editable install, else the
    ``agents/`` folder of the source tree this module is imported from."""
    try:
        return Path(str(importlib.resources.files("mt_gym.agents")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1] / "agents"


def _shipped(path: str) -> str | None:
    rel = _under(path, os.path.abspath(shipped_agents_dir()))
    return None if rel is None else str(PurePosixPath("agents", rel))


def recorded_path(path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> str:
    """``path`` as a record names it (module docstring): relative to ``root`` (default: the
    current working directory, the command's).

    ``""`` stays ``""`` (a path not given); a relative value that is no path (``latest``,
    ``shipped``) passes unchanged, as every relative path inside ``root`` does.

    Examples
    --------
    >>> recorded_path("/work/repo/runs/a__ppo__1__7", root="/work/repo")
    'runs/a__ppo__1__7'
    >>> recorded_path("./agents", root="/work/repo")
    'agents'
    >>> recorded_path("/tmp/learn/runs", root="/work/repo")
    '{outside}/runs'
    """
    text = os.fspath(path)
    if not text:
        return ""
    base = os.path.abspath(os.fspath(root) if root is not None else os.getcwd())
    full = os.path.normpath(os.path.join(base, text))
    rel = _under(full, base)
    if rel is not None:
        return rel
    shipped = _shipped(full)
    if shipped is not None:
        return shipped
    name = os.path.basename(full.rstrip(os.sep))
    return f"{OUTSIDE}/{name}" if name else OUTSIDE


def recorded_paths(values: Mapping[str, Any], keys: Iterable[str],
                   root: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """``values`` (a command's arguments, say) with the strings and paths under ``keys``
    named by :func:`recorded_path`; the other values as they are.

    >>> recorded_paths({"out_dir": "/work/repo/results/lqr", "seed": 3}, ["out_dir"],
    ...                root="/work/repo")
    {'out_dir': 'results/lqr', 'seed': 3}
    """
    names = set(keys)
    return {k: recorded_path(v, root) if k in names and isinstance(v, (str, os.PathLike)) else v
            for k, v in values.items()}


#: A word of a command line that is an absolute path, alone or as ``--flag=PATH``.
_ABSOLUTE_WORD = re.compile(r"^(--?[\w-]+=)?((?:/|[A-Za-z]:[\\/]).*)$")


def recorded_command(command: str, root: str | os.PathLike[str] | None = None) -> str:
    """A command line with every word that is an absolute path named by :func:`recorded_path`
    (relative to ``root``, default the working directory); the rest, spacing included, as
    written.

    >>> recorded_command("mt-gym train --runs-dir /work/repo/runs --out-dir=/tmp/a/agents",
    ...                root="/work/repo")
    'mt-gym train --runs-dir runs --out-dir={outside}/agents'
    """
    def word(text: str) -> str:
        match = _ABSOLUTE_WORD.match(text)
        if match is None or not os.path.isabs(match.group(2)):
            return text
        return (match.group(1) or "") + recorded_path(match.group(2), root)

    return "".join(part if part.isspace() or not part else word(part)
                   for part in re.split(r"(\s+)", command))


#: Output flags as commands recorded before their renaming spell them -> today's spelling
#: (every command shares ``--out-dir``, ``--overwrite`` and ``--update-readme``).
RENAMED_FLAGS = {"--save-dir": "--out-dir", "--results-dir": "--out-dir", "--out": "--out-dir",
                 "--force": "--overwrite", "--readme": "--update-readme"}


def current_flags(command: str) -> str:
    """A recorded command line with its output flags spelled as today's commands take them, so
    that a report shows a command that runs; the record itself stays what ran.

    >>> current_flags("mt-gym train --seed 1 --save-dir=agents --force")
    'mt-gym train --seed 1 --out-dir=agents --overwrite'
    >>> current_flags("mt-gym reproduce --out results/paper --no-readme")
    'mt-gym reproduce --out-dir results/paper'
    """
    words = []
    for word in command.split(" "):
        flag, eq, value = word.partition("=")
        if flag == "--no-readme":  # leaving the README alone is the default now
            continue
        words.append(RENAMED_FLAGS[flag] + eq + value if flag in RENAMED_FLAGS else word)
    return " ".join(words)
