"""Where the vector env's step goes with every variant on: a profile of ``mt-gym bench-env``'s
every-variant env (:data:`mt_gym.speed.ALL_VARIANTS`) under random actions, per sub-env.

Prints the whole step's time per column (timed without the profiler), the resets per step, the
largest items of a ``cProfile`` run of the same steps, and the time of the variant batch's
resets (new plants, their exact-step constants) with all they call (time per column, the
profiler's overhead included)::

    python baselines/profile_variants.py

About 10 s. Nothing is written.
"""

from __future__ import annotations

import cProfile
import pstats
import time
from dataclasses import dataclass

import gymnasium as gym

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.cli.args import parse_dataclass
from mt_gym.ids import ENV_ID
from mt_gym.speed import ALL_VARIANTS


@dataclass
class Args:
    num_envs: int = 4096
    """sub-envs"""
    steps: int = 100
    """steps timed, then profiled"""
    top: int = 8
    """profile items printed (by own time)"""
    seed: int = 0
    """seed of the env and its random actions"""


def main(args: Args) -> dict[str, float]:
    n = args.num_envs
    venv = gym.make_vec(ENV_ID, num_envs=n, **ALL_VARIANTS)
    venv.reset(seed=args.seed)
    venv.action_space.seed(args.seed)
    actions = [venv.action_space.sample() for _ in range(16)]
    for k in range(20):  # past the first resets
        venv.step(actions[k % 16])
    done, start = 0, time.perf_counter()
    for k in range(args.steps):
        _, _, terminated, truncated, _ = venv.step(actions[k % 16])
        done += int((terminated | truncated).sum())
    per_column = (time.perf_counter() - start) / (args.steps * n) * 1e9
    print(f"whole step: {per_column:.0f} ns per column; {done / args.steps:.0f} resets per step")
    profile = cProfile.Profile()
    profile.enable()
    for k in range(args.steps):
        venv.step(actions[k % 16])
    profile.disable()
    stats = pstats.Stats(profile)
    rows = sorted(stats.stats.items(), key=lambda item: -item[1][2])[:args.top]  # own time
    scale = 1e9 / (args.steps * n)
    print("largest own times, ns per column (profiled): own, with what it calls")
    for (file, line, name), (_, calls, own, total, _) in rows:
        print(f"  {own * scale:6.0f} {total * scale:6.0f}  {name} ({file.rsplit('/', 1)[-1]}:"
              f"{line}, {calls / args.steps:g} calls a step)")
    resets = [v[3] for (file, _, name), v in stats.stats.items()
              if name == "reset" and file.endswith("variant_batch.py")]
    print(f"the variant batch's resets, with what they call: {sum(resets) * scale:.0f} ns per "
          "column (profiled)")
    return {"ns_per_column": per_column, "resets_per_step": done / args.steps}


if __name__ == "__main__":
    main(parse_dataclass(Args, None, description=__doc__.splitlines()[0]))
