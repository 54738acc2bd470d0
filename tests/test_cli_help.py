"""The command line as a user meets it: ``--version``, help text without markup, every flag
listed with its help."""

from __future__ import annotations

import dataclasses
import importlib
import re

import pytest

from mt_gym.cli import SUBCOMMANDS, main

MARKUP = re.compile(r"``|:[a-z]+:`|::$", re.MULTILINE)


def test_version(capsys):
    import mt_gym

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"mt-gym {mt_gym.__version__}"


def test_top_level_help_lists_every_command_without_markup(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "--version" in out and not MARKUP.search(out)
    for name in SUBCOMMANDS:
        assert name in out


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_command_help_is_plain_and_shows_every_flag(capsys, command):
    pytest.importorskip("yaml")
    try:
        with pytest.raises(SystemExit) as exit_:
            main([command, "--help"])
    except ModuleNotFoundError as exc:  # an extra this environment lacks
        pytest.skip(str(exc))
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert not MARKUP.search(out), MARKUP.search(out)
    module = importlib.import_module(SUBCOMMANDS[command][0])
    for value in vars(module).values():
        if dataclasses.is_dataclass(value) and isinstance(value, type) and \
                value.__module__.startswith("mt_gym") and f"--{_first_flag(value)}" in out:
            for f in dataclasses.fields(value):
                if f.init and not f.metadata.get("positional"):
                    flag = "--" + f.name.replace("_", "-")
                    assert re.search(rf"^\s+{re.escape(flag)}\b.*\S", out, re.MULTILINE), flag


def _first_flag(cls: type) -> str:
    first = next(f for f in dataclasses.fields(cls) if not f.metadata.get("positional"))
    return first.name.replace("_", "-")


def test_packaged_hyperparameter_files_are_found_by_importlib_resources():
    from mt_gym.rl.hyperparams import default_hyperparams_path
    from mt_gym.rl.zoo import shipped_agents_dir

    for algo in ("ppo", "sac"):
        path = default_hyperparams_path(algo)
        assert path.is_file() and path.parent.parent == shipped_agents_dir()
