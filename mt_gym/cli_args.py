"""Command-line flags from a typed ``Args`` dataclass (CleanRL style: one flag per field,
``--field-name``, help from the field's docstring given in ``metadata['help']``)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any, TypeVar

__all__ = ["parse_dataclass", "flag_help"]

T = TypeVar("T")


def flag_help(text: str) -> dict[str, str]:
    """``field(metadata=flag_help("..."))``: the help text :func:`parse_dataclass` shows."""
    return {"help": text}


def _bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected a boolean, got {text!r}")


def parse_dataclass(cls: type[T], argv: list[str] | None, description: str = "",
                    prog: str | None = None) -> T:
    """Parse ``argv`` into an instance of the dataclass ``cls``.

    Booleans take ``--flag`` / ``--no-flag`` or ``--flag true|false``; the field types must be
    ``bool``, ``int``, ``float`` or ``str``, or tuples or lists of one of them (several values,
    typed like the default's first element).
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    defaults = cls()
    for f in dataclasses.fields(cls):
        default = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        help_text = f.metadata.get("help", "") + f" (default: {default!r})"
        kwargs: dict[str, Any] = {"dest": f.name, "default": default, "help": help_text}
        if isinstance(default, bool):
            parser.add_argument(flag, nargs="?", const=True, type=_bool, **kwargs)
            parser.add_argument("--no-" + f.name.replace("_", "-"), dest=f.name,
                                action="store_false", help=argparse.SUPPRESS)
        elif isinstance(default, (tuple, list)):
            item = type(default[0]) if default else str
            parser.add_argument(flag, nargs="*", type=item, **kwargs)
        else:
            parser.add_argument(flag, type=type(default), **kwargs)
    ns = vars(parser.parse_args(argv))
    ns = {k: type(getattr(defaults, k))(v) if isinstance(getattr(defaults, k), (tuple, list))
          else v for k, v in ns.items()}
    return cls(**ns)
