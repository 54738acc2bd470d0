"""Run the reliability tests and count them for the README's Reliability section.

Runs ``tests/test_failure_safety.py`` (commands, caches, files, faults) and
``tests/test_input_validation.py`` (env arguments, actions, reset options) under pytest and
counts the test cases by what they guard (the test names, see ``tests/test_failure_safety.py``):

* bad inputs tried: the env-input cases that feed bad input (named ``*refuse*`` or
  ``*raise*``), the command-line cases (``test_cli_error_*``) and the bad config files
  (``test_bad_file_*``); clear errors: those of them that pass (the error is raised, names the
  field, and for the commands is one line with exit status 2); the ``*_any_*`` cases among them
  are hypothesis properties, each over many generated inputs;
* silent wrong results: failing ``test_silent_*`` cases (a damaged cache
  entry reused, a mismatched resume accepted); target 0;
* data-loss cases: failing ``test_data_loss_*``/``test_fault_*`` cases (a file modified or lost,
  a kill -9 that loses work); target 0.

Examples::

    python baselines/reliability.py                                # print the table
    python baselines/reliability.py --workers 2 --update-readme README.md
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from mt_gym.cli.args import parse_dataclass
from mt_gym.outputs import RESULTS_ROOT, ReportOptions, readme_option, replace_marked_block, write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
FILES = ("tests/test_failure_safety.py", "tests/test_input_validation.py")


@dataclass
class Args(ReportOptions):
    """The flags of ``baselines/reliability.py``."""

    out_dir: str = f"{RESULTS_ROOT}/reliability"
    """folder for reliability.json and reliability.md"""
    workers: int = 0
    """pytest-xdist workers (0: one process)"""
    update_readme: str = readme_option()
    """README whose reliability block is rewritten ('' to leave it alone)"""


def kind(classname: str, name: str) -> str:
    """What a test case guards (module docstring)."""
    if classname.endswith("test_input_validation"):
        return "env input" if "refuse" in name or "raise" in name else "other"
    for prefix, what in (("test_cli_error_", "command input"), ("test_bad_file_", "config file"),
                         ("test_silent_", "silent result"), ("test_data_loss_", "data loss"),
                         ("test_fault_", "data loss")):
        if name.startswith(prefix):
            return what
    return "other"


def run_tests(workers: int) -> list[dict[str, str]]:
    """Every test case of :data:`FILES`: its kind and outcome (passed, failed, skipped)."""
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp, "junit.xml")
        cmd = [sys.executable, "-m", "pytest", *FILES, "-q", "-p", "no:cacheprovider",
               f"--junitxml={xml}", *(["-n", str(workers)] if workers else [])]
        subprocess.run(cmd, cwd=ROOT, check=False)
        cases = []
        for case in ET.parse(xml).getroot().iter("testcase"):
            children = {child.tag for child in case}
            outcome = ("failed" if children & {"failure", "error"}
                       else "skipped" if "skipped" in children else "passed")
            cases.append({"kind": kind(case.get("classname", ""), case.get("name", "")),
                          "name": case.get("name", ""), "outcome": outcome})
    return cases


def figures(cases: list[dict[str, str]]) -> dict[str, int]:
    def count(kinds: tuple[str, ...], outcome: str | None = None) -> int:
        return sum(c["kind"] in kinds and (outcome is None or c["outcome"] == outcome)
                   for c in cases)

    inputs = ("env input", "command input", "config file")
    return {"inputs_tried": count(inputs), "clear_errors": count(inputs, "passed"),
            "silent_guards": count(("silent result",)),
            "silent_wrong_results": count(("silent result",), "failed"),
            "data_loss_guards": count(("data loss",)),
            "data_loss_cases": count(("data loss",), "failed"),
            "properties": sum(c["kind"] in inputs and "_any_" in c["name"] for c in cases),
            "other": count(("other",)),
            "skipped": sum(c["outcome"] == "skipped" for c in cases), "n_cases": len(cases)}


def markdown(f: dict[str, int]) -> str:
    return "\n".join([
        "| what | tried | result |", "|---|---|---|",
        f"| bad inputs (env arguments, actions, reset options; command flags; config files) "
        f"| {f['inputs_tried']} | {f['clear_errors']} clear errors |",
        f"| damaged caches, mismatched resumes | {f['silent_guards']} | "
        f"{f['silent_wrong_results']} silent wrong results |",
        f"| default outputs, overwrites, concurrent runs, kill -9 then resume | "
        f"{f['data_loss_guards']} | {f['data_loss_cases']} data-loss cases |",
        "",
        "Counted by `python baselines/reliability.py --out-dir results/reliability --overwrite "
        f"--update-readme README.md` over the {f['n_cases']} test cases of "
        f"`{FILES[0]}` and `{FILES[1]}` ({f['skipped']} skipped; {f['properties']} of the "
        "bad-input cases are hypothesis properties, each over many generated inputs; "
        f"{f['other']} other cases check accepted inputs and the specs)."])


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, prog="baselines/reliability.py",
                           description=__doc__ or "")
    args.refuse_existing(("reliability.json", "reliability.md"))
    cases = run_tests(args.workers)
    f = figures(cases)
    md = markdown(f)
    out = Path(args.out_dir)
    write_text_atomic(out / "reliability.json", json.dumps({"figures": f, "cases": cases},
                                                           indent=1) + "\n")
    write_text_atomic(out / "reliability.md", md + "\n")
    if args.update_readme:
        replace_marked_block(args.update_readme, "reliability", md)
    print(md)
    failed = f["n_cases"] - f["skipped"] - sum(c["outcome"] == "passed" for c in cases)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
