"""The same bits on every x86-64 CPU: the closed loop under each dispatch level this machine can
force (``tests/dispatch_levels.py``), and the compiled kernel built for each instruction set."""

from __future__ import annotations

import ast
import importlib.machinery
import importlib.util
import re
import shutil
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from mt_gym.envs import compiled as env_compiled
from mt_gym.envs.vector import AgonistAntagonistVectorEnv
from mt_gym.plant import compiled
from mt_gym.speed import ALL_VARIANTS

from .dispatch_levels import cpu_flags, levels, run_probe

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def default_probe():
    return run_probe({})


@pytest.mark.parametrize("name", list(levels()))
def test_closed_loop_is_the_same_bits_under_each_dispatch_level(name, default_probe):
    """Constants, the LQR's gain, rollouts with every variant on, the PD, the LQR under a
    mismatch, the tracking LQR and a shipped SAC agent under a mismatch: each digest as under
    the libraries' own choice for this CPU."""
    assert run_probe(levels()[name]) == default_probe


#: gcc's name of each level the kernel is cloned for (setup.py's target_clones: v4, v3 and the
#: default, plain x86-64) and the CPU flags it needs.
ISA_LEVELS = {"x86-64": set(),
              "x86-64-v3": {"avx2", "fma", "bmi2"},
              "x86-64-v4": {"avx512f", "avx512bw", "avx512dq", "avx512vl"}}


def _kernel_flags() -> list[str]:
    """``_FLAGS`` of ``setup.py``, the flags the kernel is built with (read, not repeated)."""
    match = re.search(r"^_FLAGS = (\[.*?\])", (ROOT / "setup.py").read_text(), re.M)
    assert match, "setup.py: no _FLAGS list"
    return list(ast.literal_eval(match.group(1)))


def _build(level: str, folder: Path, name: str, source: Path):
    """A compiled module built for one instruction set only (no clones), loaded."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    target = folder / f"{name}{suffix}"
    subprocess.run(["gcc", *_kernel_flags(), f"-march={level}", "-DMT_GYM_NO_CLONES",
                    "-shared", "-fPIC", "-I", sysconfig.get_paths()["include"],
                    str(source), "-o", str(target), "-lm"],
                   check=True, capture_output=True)
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rollout(n: int = 16, steps: int = 100, **kwargs) -> list[np.ndarray]:
    env = AgonistAntagonistVectorEnv(n, **kwargs)
    obs, info = env.reset(seed=3)
    rng = np.random.default_rng(3)
    out = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(rng.uniform(-0.2, 1.2, (n, 2)))
        out += [obs, reward, term, trunc, info["state"]]
    return out


@pytest.mark.skipif(shutil.which("gcc") is None or compiled.kernel() is None
                    or env_compiled.kernel() is None, reason="needs gcc and the built kernels")
def test_kernel_built_for_each_instruction_set_gives_the_same_bits(tmp_path, monkeypatch):
    """Every ``target_clones`` variant the built kernels (the plant's and the envs') may pick
    that this CPU runs, built on its own, steps the vector env, plain and with every variant,
    to the same bits as the built kernels and as the numpy step."""
    flags = cpu_flags()
    built = [(kw, _rollout(**kw)) for kw in ({}, ALL_VARIANTS)]
    monkeypatch.setenv(compiled.ENV_VAR, "numpy")
    for kw, rollout in built:
        assert all(np.array_equal(a, b) for a, b in zip(_rollout(**kw), rollout, strict=True))
    monkeypatch.delenv(compiled.ENV_VAR)
    runnable = [level for level, need in ISA_LEVELS.items() if need <= flags]
    for level in runnable:
        folder = tmp_path / level
        folder.mkdir()
        monkeypatch.setattr(compiled, "_module", _build(level, folder, "_kernel",
                                                        ROOT / "mt_gym" / "plant" / "_kernel.c"))
        monkeypatch.setattr(env_compiled, "_module", _build(
            level, folder, "_task_kernel", ROOT / "mt_gym" / "envs" / "_kernel" / "task.c"))
        for kw, rollout in built:
            got = _rollout(**kw)
            assert all(np.array_equal(a, b) for a, b in zip(got, rollout, strict=True)), level
