"""Command-line flags from a typed config dataclass, the one argument layer of ``mt-gym``.

CleanRL style: one ``--field-name`` flag per field, its help the field's attribute docstring
(the string literal under the field, as tyro reads it), its default and type the field's. The
libraries only declare their config dataclasses; this module is the only one that imports
:mod:`argparse`.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re
import textwrap
from functools import cache
from typing import Any, TypeVar

__all__ = ["attribute_docs", "parse_dataclass"]

T = TypeVar("T")


def positional(default: Any = "") -> Any:
    """``config: str = positional()``: the field is a positional argument, not a ``--flag``."""
    return dataclasses.field(default=default, metadata={"positional": True})


@cache
def attribute_docs(cls: type) -> dict[str, str]:
    """Field name -> the docstring written under it in the class body (and its bases'), with
    whitespace collapsed: the help text of the field's flag."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):  # no source (frozen app): flags without help
            continue
        body = ast.parse(source).body[0].body  # type: ignore[attr-defined]
        for node, after in zip(body, body[1:], strict=False):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def plain_text(text: str) -> str:
    """Docstring text as a terminal shows it: Sphinx roles (``:mod:`x```) reduced to their
    target, double backquotes dropped, a literal-block ``::`` shown as ``:``.

    >>> plain_text("see (:mod:`mt_gym.rl.training`), ``--seed``; Examples::")
    'see (mt_gym.rl.training), --seed; Examples:'
    """
    text = _ROLE.sub(r"\1", text).replace("``", "")
    return re.sub(r"::$", ":", text, flags=re.MULTILINE)


def _bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected a boolean, got {text!r}")


def _build(cls: type, description: str, prog: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=plain_text(description),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = cls()
    docs = attribute_docs(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = getattr(defaults, f.name)
        text = plain_text(docs.get(f.name, ""))
        if f.metadata.get("positional"):
            parser.add_argument(f.name, help=text)
            continue
        flag = "--" + f.name.replace("_", "-")
        kwargs: dict[str, Any] = {"dest": f.name, "default": default,
                                  "help": f"{text} (default: {default!r})"}
        if f.metadata.get("metavar"):
            kwargs["metavar"] = f.metadata["metavar"]
        if isinstance(default, bool):
            if f.name.startswith("no_"):
                # a negative name would give --no-no-...: name the field for what it turns on
                raise TypeError(f"{cls.__name__}.{f.name}: a boolean field must not be named no_...")
            parser.add_argument(flag, nargs="?", const=True, type=_bool, metavar="BOOL", **kwargs)
            parser.add_argument("--no-" + f.name.replace("_", "-"), dest=f.name,
                                action="store_false", help=f"same as {flag} false")
        elif isinstance(default, (tuple, list)):
            item = type(default[0]) if default else str
            parser.add_argument(flag, nargs="*", type=item, **kwargs)
        else:
            parser.add_argument(flag, type=type(default), **kwargs)
    return parser


def parse_dataclass(cls: type[T], argv: list[str] | None, description: str = "",
                    prog: str | None = None) -> T:
    """Parse ``argv`` into an instance of the dataclass ``cls``.

    Booleans take ``--flag`` / ``--no-flag`` or ``--flag true|false`` (a boolean field named
    ``no_...`` is refused: its flags would be a double negation); a field's ``metavar``
    metadata names its value in the help (``--update-readme FILE``); the field types must be
    ``bool``, ``int``, ``float`` or ``str``, or tuples or lists of one of them (several values,
    typed like the default's first element). A value the dataclass refuses in its
    ``__post_init__`` (a ``ValueError``) is reported as a usage error naming the field.
    """
    parser = _build(cls, description, prog)
    defaults = cls()
    ns = vars(parser.parse_args(argv))
    ns = {k: type(getattr(defaults, k))(v) if isinstance(getattr(defaults, k), (tuple, list))
          else v for k, v in ns.items()}
    try:
        return cls(**ns)
    except ValueError as exc:
        parser.error(str(exc))
        raise  # unreachable: parser.error exits
