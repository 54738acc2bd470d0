"""How ``mt-gym`` reports a failed command: one line on stderr that names the problem and its
fix, exit status 2 (:data:`EXIT_ERROR`, argparse's); the traceback only with ``mt-gym --debug``.
"""

from __future__ import annotations

import re

__all__ = ["EXIT_ERROR", "one_line"]

#: Exit status of a command that failed on its input or its environment (argparse's too).
EXIT_ERROR = 2
#: Import names whose distribution is named otherwise.
_DISTRIBUTIONS = {"yaml": "pyyaml", "sklearn": "scikit-learn"}


def missing_extra(module: str) -> str | None:
    """The extra of mt_gym whose requirements (the installed package's metadata, i.e.
    ``pyproject.toml``) list the distribution of the top-level ``module``, or ``None``."""
    from importlib import metadata

    top = module.split(".")[0]
    dist = _DISTRIBUTIONS.get(top, top).replace("_", "-").lower()
    try:
        requires = metadata.requires("mt_gym") or []
    except metadata.PackageNotFoundError:
        return None
    for req in requires:
        m = re.match(r"\s*([A-Za-z0-9_.\-]+)(?:\[[^\]]*\])?[^;]*;\s*extra\s*==\s*['\"]([^'\"]+)['\"]",
                     req)
        if m and m.group(1).replace("_", "-").lower() == dist and m.group(2) != "dev":
            return m.group(2)
    return None


def one_line(exc: BaseException) -> str:
    """``exc`` as one line that names the problem and, where known, the fix."""
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        extra = missing_extra(exc.name)
        fix = (f'pip install "mt_gym[{extra}]"' if extra
               else f"pip install {_DISTRIBUTIONS.get(exc.name.split('.')[0], exc.name)}")
        return f"the package {exc.name.split('.')[0]!r} is not installed; fix: {fix}"
    text = " ".join(str(exc).split())
    if isinstance(exc, (ValueError, FileExistsError)):
        return text or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.strerror or type(exc).__name__}: {exc.filename}"
    return f"{type(exc).__name__}: {text} (run `mt-gym --debug ...` for the traceback)"
