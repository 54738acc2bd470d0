"""The CPU dispatch levels that one machine can force, and the probe that digests a closed loop.

A result of mt_gym must be the same bits on every x86-64 CPU. What a CPU changes is which code
its libraries pick at load time: OpenBLAS's kernels (``OPENBLAS_CORETYPE``), numpy's SIMD loops
(``NPY_DISABLE_CPU_FEATURES``), torch's (``ATEN_CPU_CAPABILITY``), the compiled kernel's clone
(``target_clones``: checked by building each clone, ``tests/test_dispatch_levels.py``) and the
numpy step that stands in for the kernel (``MT_GYM_KERNEL=numpy``). Each can be forced down to
what an older CPU would pick, one at a time or all at once, on this machine.

Run as a script, this runs the tests that compare with committed results (marker
``committed``) under every level, the way CI does after the suite::

    python tests/dispatch_levels.py            # every level this CPU can run
    python tests/dispatch_levels.py --list     # the levels and their variables

Run with ``--probe``, it prints one line of digests of a closed loop (the exact step's
constants, the LQR's gain, rollouts of the analytic controllers with every variant on, a
shipped agent under a mismatch): the test compares that line across levels.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: OpenBLAS's x86-64 core types, oldest first: SSE3, then AVX, then AVX2 with FMA, then AVX-512.
OPENBLAS_CORES = {"Prescott": "sse3", "Sandybridge": "avx", "Haswell": "avx2",
                  "SkylakeX": "avx512f"}


def cpu_flags() -> set[str]:
    """The flags of this CPU (``/proc/cpuinfo``; empty where there is none)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def numpy_dispatched_features() -> list[str]:
    """The SIMD targets numpy found on this CPU beyond its build's baseline."""
    from numpy._core import _multiarray_umath as umath

    found = umath.__cpu_features__
    baseline = set(umath.__cpu_baseline__)
    return [f for f in umath.__cpu_dispatch__ if found.get(f) and f not in baseline]


def levels() -> dict[str, dict[str, str]]:
    """Each forced level's environment variables, by name; ``lowest`` forces all at once."""
    flags = cpu_flags()
    out: dict[str, dict[str, str]] = {}
    for core, flag in OPENBLAS_CORES.items():
        if flag in flags or (flag == "sse3" and "pni" in flags):
            out[f"openblas-{core}"] = {"OPENBLAS_CORETYPE": core}
    features = numpy_dispatched_features()
    if features:
        out["numpy-baseline"] = {"NPY_DISABLE_CPU_FEATURES": " ".join(features)}
    out["torch-default"] = {"ATEN_CPU_CAPABILITY": "default"}
    out["numpy-step"] = {"MT_GYM_KERNEL": "numpy"}
    lowest = {"OPENBLAS_CORETYPE": "Prescott", "ATEN_CPU_CAPABILITY": "default"}
    if features:
        lowest["NPY_DISABLE_CPU_FEATURES"] = " ".join(features)
    out["lowest"] = lowest
    return out


def environment(level: dict[str, str]) -> dict[str, str]:
    """This process's environment with ``level`` forced (and no other level's variable)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "ATEN_CPU_CAPABILITY",
                        "MT_GYM_KERNEL", "OPENBLAS_L2_SIZE")}
    env.update(level)
    return env


# -- the probe -----------------------------------------------------------------------------------

def _digest(*arrays: object) -> str:
    import numpy as np

    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def probe() -> dict[str, str]:
    """Digests of the computations whose bits a CPU could change."""
    import gymnasium as gym
    import numpy as np

    import mt_gym  # noqa: F401 (registers the envs)
    from mt_gym.benchmark.cases import benchmark_cases
    from mt_gym.benchmark.robustness import conditions
    from mt_gym.controllers import SwitchedLQR, SwitchedTanhPD
    from mt_gym.controllers.tracking import TrackingLQR
    from mt_gym.evaluation import rollout
    from mt_gym.plant import PlantParams
    from mt_gym.plant.zoh import StepConstants
    from mt_gym.speed import ALL_VARIANTS

    out: dict[str, str] = {}
    c = [StepConstants.of(PlantParams(), dt) for dt in (0.001, 0.01)]
    out["constants"] = _digest(*(k.affine_map for k in c), *(k.exp_lam for k in c))
    lqr = SwitchedLQR()
    out["lqr-gain"] = _digest(lqr.gain)
    env = gym.make("AgonistAntagonist-v0", **ALL_VARIANTS)
    states = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(100):
            _, r, term, trunc, info = env.step(rng.uniform(0, 1, 2))
            states += [info["state"], [r]]
            if term or trunc:
                break
    out["every-variant"] = _digest(*states)
    cases = benchmark_cases()[:3]
    for name, policy, kwargs in (
            ("pd", SwitchedTanhPD(), {}),
            ("lqr-f0m-x0.5", lqr, conditions.CONDITIONS["f0m-x0.5"].env_kwargs),
            ("lqr-track", TrackingLQR(), conditions.CONDITIONS["tracking"].env_kwargs)):
        runs = []
        for k, case in enumerate(cases):
            control_dt = getattr(policy, "control_dt", 0.01)
            e = gym.make("AgonistAntagonist-v0", control_dt=control_dt, **kwargs)
            traj = rollout(e, policy, seed=k, options={"state": case.state})
            runs += [traj.states, traj.actions]
        out[name] = _digest(*runs)
    try:
        import torch
    except ImportError:
        return out
    torch.set_num_threads(1)
    from mt_gym.rl.loading import load_agent

    folder = ROOT / "agents" / "sac" / "AgonistAntagonistRandomized-v0_2"
    agent = load_agent(folder, "AgonistAntagonistRandomized-v0")
    runs = []
    for k, case in enumerate(cases):
        e = gym.make("AgonistAntagonist-v0", **conditions.CONDITIONS["f0m-x0.5"].env_kwargs)
        traj = rollout(e, agent, seed=k, options={"state": case.state})
        runs += [traj.states, traj.actions]
    out["sac-rand-2-f0m-x0.5"] = _digest(*runs)
    return out


def run_probe(level: dict[str, str]) -> dict[str, str]:
    """:func:`probe` in a fresh process under ``level``."""
    done = subprocess.run([sys.executable, __file__, "--probe"], env=environment(level),
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    if done.returncode:
        raise RuntimeError(f"the probe failed under {level}:\n{done.stderr[-3000:]}")
    return dict(item.split("=", 1) for item in done.stdout.split())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true", help="print the levels and exit")
    parser.add_argument("--probe", action="store_true", help="print the probe's digests")
    args, pytest_args = parser.parse_known_args(argv)  # the rest goes to pytest (e.g. -n 2)
    if args.probe:
        print(" ".join(f"{k}={v}" for k, v in probe().items()))
        return 0
    if args.list:
        for name, level in levels().items():
            print(name, " ".join(f"{k}={v}" for k, v in level.items()))
        return 0
    failed = []
    for name, level in levels().items():
        print(f"== {name}: {' '.join(f'{k}={v}' for k, v in level.items())}", flush=True)
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "committed",
                               "-p", "no:cacheprovider", *pytest_args],
                              env=environment(level), cwd=ROOT)
        if done.returncode:
            failed.append(name)
    if failed:
        print(f"failed under: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
