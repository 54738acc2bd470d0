"""Would a compiled kernel make the vector env faster? Times, interleaved in one process:

* the exact step of 4096 sub-envs as numpy columns (what the vector env runs) against the same
  affine map compiled by numba;
* the vector env's whole step against a numba kernel that fuses the step with the task (action
  clipping, termination, reward, float32 observation; no autoreset, no info) and against
  Gymnasium's CartPoleVectorEnv: a bound on what any single-threaded compiled env could reach.

    pip install numba && python baselines/bench_numba_step.py

Not a dependency of mt_gym: this script documents why the package stays numpy-only (see the
README's Speed section).
"""

from __future__ import annotations

import math
import timeit
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.ids import ENV_ID
from mt_gym.plant import PlantParams, exact_step
from mt_gym.task import RewardWeights, TerminalRegion, TerminationLimits, observation_scale


@dataclass
class Args:
    num_envs: int = 4096
    """Sub-envs per step."""
    repeats: int = 1000
    """Timed calls of each kernel."""
    rounds: int = 7
    """Interleaved rounds of the whole-step comparison (medians are reported)."""


def _column_step():
    """The exact step of one sub-env (column ``k``) as compiled code, shared by both kernels."""
    import numba

    @numba.njit(inline="always")
    def column_step(M, lam, E, c1, c2, c3, h, x, k, u0, u1, z, out):  # noqa: N803 (the maths)
        for r in range(4):
            z[r] = x[r, k]
        for j, uj in ((0, u0), (1, u1)):
            mu = c1[j] + c2[j] * uj
            e = math.exp(-h * mu)
            a_inf = c3[j] * uj / mu
            gap = x[4 + j, k] - a_inf
            z[4 + j] = a_inf
            out[4 + j, k] = a_inf + gap * e
            for i in range(4):
                z[6 + 4 * j + i] = gap * (E[i] - e) / (lam[i] + mu)
        for r in range(4):
            s = 0.0
            for m in range(14):
                s += M[r, m] * z[m]
            out[r, k] = s

    return column_step


def compiled_kernel():
    """The exact step of every column, as the numpy column step computes it."""
    import numba

    column_step = _column_step()

    @numba.njit
    def advance(M, lam, E, c1, c2, c3, h, x, u, out):  # noqa: N803
        z = np.empty(14)
        for k in range(x.shape[1]):
            column_step(M, lam, E, c1, c2, c3, h, x, k, u[0, k], u[1, k], z, out)

    return advance


def fused_kernel():
    """The step plus the task's per-sub-env work in one loop."""
    import numba

    column_step = _column_step()

    @numba.njit
    def step(M, lam, E, c1, c2, c3, h, x, u, out, obs, inv_scale, region, weights,  # noqa: N803
             reward, ended):
        z = np.empty(14)
        for k in range(x.shape[1]):
            u0, u1 = min(max(u[k, 0], 0.0), 1.0), min(max(u[k, 1], 0.0), 1.0)
            column_step(M, lam, E, c1, c2, c3, h, x, k, u0, u1, z, out)
            err, v = out[0, k], out[1, k]
            ended[k] = not (region[0] <= err <= region[1] and abs(v) <= region[2]
                            and abs(out[2, k]) <= region[3] and abs(out[3, k]) <= region[4])
            reward[k] = -(weights[0] * err * err + weights[1] * v * v
                          + weights[2] * (u0 * u0 + u1 * u1))
            for r in range(6):
                obs[k, r] = out[r, k] * inv_scale[r]

    return step


def _constants(step):
    """The exact step's constants in the kernels' argument order."""
    return (np.ascontiguousarray(step._affine_map), step.eigenvalues.copy(),
            np.exp(step.eigenvalues * step.dt),
            *(np.ascontiguousarray(c) for c in step.activation_rates), step.dt)


def whole_step_comparison(args: Args) -> None:
    n, p = args.num_envs, PlantParams()
    step = exact_step(p, 0.01)
    rng = np.random.default_rng(1)
    actions = rng.uniform(0, 0.01, (50, n, 2)).astype(np.float32)
    cart_actions = rng.integers(0, 2, (50, n))
    x = np.zeros((6, n))
    x[0] = rng.uniform(-0.1, 0.1, n)
    w, region = RewardWeights(), TerminalRegion.of(p, TerminationLimits())
    consts = _constants(step)
    task = (1.0 / observation_scale(p), np.array(list(vars(region).values())),
            np.array([w.error / p.error_bound**2, w.velocity, w.effort]))
    kernel = fused_kernel()
    ours = gym.make_vec(ENV_ID, num_envs=n)
    cartpole = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    ours.reset(seed=0)
    cartpole.reset(seed=0)
    count = [0]

    def fused() -> None:
        a = actions[count[0] % 50]
        count[0] += 1
        if not np.isfinite(a).all():  # the env's one check that stays outside the loop
            raise ValueError("action must be finite")
        kernel(*consts, x, a, np.empty((6, n)), np.empty((n, 6), np.float32), *task,
               np.empty(n), np.empty(n, np.bool_))

    def env_step() -> None:
        ours.step(actions[count[0] % 50])
        count[0] += 1

    def cart_step() -> None:
        cartpole.step(cart_actions[count[0] % 50])
        count[0] += 1

    fused()
    contestants = {"fused numba kernel": fused, f"{ENV_ID} native": env_step,
                   "CartPoleVectorEnv": cart_step}
    times: dict[str, list[float]] = {name: [] for name in contestants}
    for _ in range(args.rounds):
        for name, fn in contestants.items():
            times[name].append(min(timeit.repeat(fn, number=100, repeat=3)) / 100)
    cart = np.array(times["CartPoleVectorEnv"])
    print(f"N = {n}, whole step, medians of {args.rounds} interleaved rounds:")
    for name, t in times.items():
        ratio = np.median(cart / np.array(t))
        print(f"  {name:28s} {np.median(t) * 1e6:7.1f} us/step, speed / CartPoleVectorEnv {ratio:.2f}")


def main(args: Args) -> None:
    step = exact_step(PlantParams(), 0.01)
    rng = np.random.default_rng(0)
    x = np.zeros((6, args.num_envs))
    x[0] = rng.uniform(-0.1, 0.1, args.num_envs)
    u = rng.uniform(0, 1, (2, args.num_envs))
    out = np.empty_like(x)
    kernel = compiled_kernel()
    consts = _constants(step)
    kernel(*consts, x, u, out)
    deviation = np.max(np.abs(out - step.advance_columns(x, u)))
    numpy_us = timeit.timeit(lambda: step.advance_columns(x, u), number=args.repeats)
    numba_us = timeit.timeit(lambda: kernel(*consts, x, u, out), number=args.repeats)
    scale = 1e6 / args.repeats
    print(f"N = {args.num_envs}: numpy columns {numpy_us * scale:.1f} us/step, "
          f"numba {numba_us * scale:.1f} us/step, ratio {numpy_us / numba_us:.2f}, "
          f"max deviation {deviation:.1e}")


if __name__ == "__main__":
    args = Args()
    main(args)
    whole_step_comparison(args)
