"""How fast the compiled kernel's loops run alone, by compiler flags: the measurement behind the
Speed section's limit.

Builds ``baselines/bench_kernel_flags.c`` (the loops of ``mt_gym/plant/_kernel_core.h`` and
``mt_gym/envs/_kernel/task_core.h`` with no Python) with gcc for this machine's instruction set
(``-march=native``; the built kernel picks its clone for it alike), once with the kernel's own
flags (``_FLAGS`` of ``setup.py``) and once with ``-ffast-math``, and runs each ``--rounds``
times interleaved: the exact step of ``--num-envs`` columns alone, then the whole task loop
(clipping, step, termination, reward, float32 observation; no autoreset), in millions of columns
per second (median and range). Where ``objdump`` is found it also counts the instructions of the
step's loop function and those that address the stack (register spills)::

    python baselines/bench_kernel_flags.py

Needs gcc; about 10 s. Builds in a temporary folder; nothing else is written.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mt_gym.cli.args import parse_dataclass

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Args:
    num_envs: int = 4096
    """columns per loop"""
    repeats: int = 2000
    """loops timed per run"""
    rounds: int = 5
    """interleaved runs of each build"""


def kernel_flags() -> list[str]:
    """``_FLAGS`` of ``setup.py``, the flags the kernel is built with (read, not repeated)."""
    match = re.search(r"^_FLAGS = (\[.*?\])", (ROOT / "setup.py").read_text(), re.M)
    if match is None:
        raise SystemExit("setup.py: no _FLAGS list")
    return list(ast.literal_eval(match.group(1)))


def _constants(folder: Path) -> tuple[Path, int]:
    """The plain task's packed constants (``CompiledTask.constants``) in a text file, and the
    episode length."""
    from mt_gym.envs import compiled
    from mt_gym.envs.columns import CompiledTask
    from mt_gym.envs.vector import AgonistAntagonistVectorEnv

    env = AgonistAntagonistVectorEnv(1)
    task = CompiledTask(env.config, compiled.kernel(), 1)
    path = folder / "constants.txt"
    np.savetxt(path, task.constants)
    return path, env.max_episode_steps


def _instructions(binary: Path) -> tuple[int, int] | None:
    """Instructions of ``plant_all`` and those that address the stack, or None without
    objdump."""
    if shutil.which("objdump") is None:
        return None
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary)], check=True,
                          capture_output=True, text=True).stdout
    body = re.search(r"<plant_all>:\n(.*?)\n\n", text, re.S)
    if body is None:
        return None
    lines = [line for line in body.group(1).splitlines() if "\t" in line]
    return len(lines), sum(("%rsp" in line or "%rbp" in line) for line in lines)


def main(args: Args) -> dict[str, dict[str, list[float]]]:
    if shutil.which("gcc") is None:
        raise SystemExit("needs gcc")
    builds = {"kernel flags": ["-march=native", *kernel_flags()],
              "-march=native -ffast-math": ["-O3", "-std=c11", "-march=native", "-ffast-math"]}
    rates: dict[str, dict[str, list[float]]] = {b: {"plant": [], "task": []} for b in builds}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        constants, limit = _constants(folder)
        binaries = {}
        for i, (name, flags) in enumerate(builds.items()):
            binaries[name] = folder / f"harness{i}"
            subprocess.run(["gcc", *flags, f"-DN={args.num_envs}", "-I",
                            str(ROOT / "mt_gym" / "envs" / "_kernel"), str(ROOT / "baselines" /
                            "bench_kernel_flags.c"), "-o", str(binaries[name])], check=True)
        for _ in range(args.rounds):
            for name, binary in binaries.items():
                out = subprocess.run([str(binary), str(constants), str(args.repeats), str(limit)],
                                     check=True, capture_output=True, text=True).stdout.split()
                rates[name]["plant"].append(float(out[0]))
                rates[name]["task"].append(float(out[1]))
        print(f"N = {args.num_envs}, M columns/s, median (range) of {args.rounds} runs:")
        for name, binary in binaries.items():
            cells = [f"{loop} {np.median(r):.1f} ({min(r):.1f}-{max(r):.1f})"
                     for loop, r in rates[name].items()]
            count = _instructions(binary)
            code = (f"; the step's loop function: {count[0]} instructions, {count[1]} of them on "
                    "the stack" if count else "")
            print(f"  {name}: {', '.join(cells)}{code}")
    return rates


if __name__ == "__main__":
    main(parse_dataclass(Args, None, description=__doc__.splitlines()[0]))
