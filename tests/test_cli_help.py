"""The command line as a user meets it: ``--version``, help text without markup, every flag
listed with its help."""

from __future__ import annotations

import dataclasses
import importlib
import re

import pytest

from mt_gym.cli import SUBCOMMANDS, main
from mt_gym.outputs import RESULTS_ROOT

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


#: Commands that write no files (none today; a new one that only prints goes here).
_WRITES_NOTHING: set[str] = set()


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_every_command_names_its_outputs_alike_without_double_negations(capsys, command):
    """The output flags are one set (--out-dir, --overwrite, --update-readme FILE where the
    command keeps a README block), and no boolean flag reads --no-no-...; defaults never name a
    committed folder."""
    pytest.importorskip("yaml")
    try:
        with pytest.raises(SystemExit):
            main([command, "--help"])
    except ModuleNotFoundError as exc:
        pytest.skip(str(exc))
    out = capsys.readouterr().out
    assert "--no-no-" not in out
    for old in ("--out ", "--save-dir", "--results-dir", "--force", "--readme "):
        assert old not in out, old
    if command not in _WRITES_NOTHING:
        assert "--out-dir" in out and "--overwrite" in out
    module = importlib.import_module(SUBCOMMANDS[command][0])
    for value in vars(module).values():  # what it writes by default: a scratch folder
        if dataclasses.is_dataclass(value) and isinstance(value, type):
            defaults = {f.name: f.default for f in dataclasses.fields(value)}
            if "out_dir" in defaults and value.__module__.startswith("mt_gym"):
                assert defaults["out_dir"] in ("", RESULTS_ROOT) or \
                    defaults["out_dir"].startswith(RESULTS_ROOT + "/"), (value, defaults["out_dir"])
                assert defaults.get("update_readme", "") == ""
    if "--update-readme" in out:
        assert "--update-readme FILE" in out


def _first_flag(cls: type) -> str:
    first = next(f for f in dataclasses.fields(cls) if not f.metadata.get("positional"))
    return first.name.replace("_", "-")


def test_packaged_hyperparameter_files_are_found_by_importlib_resources():
    from mt_gym.rl.hyperparams import default_hyperparams_path
    from mt_gym.rl.zoo import shipped_agents_dir

    for algo in ("ppo", "sac"):
        path = default_hyperparams_path(algo)
        assert path.is_file() and path.parent.parent == shipped_agents_dir()
