"""Would a compiled kernel make the vector env faster? Times the exact step of 4096 sub-envs as
numpy columns (what the vector env runs) against the same affine map compiled by numba.

    pip install numba && python baselines/bench_numba_step.py

Not a dependency of mt_gym: this script documents why the package stays numpy-only (see the
README's Speed section).
"""

from __future__ import annotations

import math
import timeit
from dataclasses import dataclass

import numpy as np

from mt_gym.plant import PlantParams, exact_step


@dataclass
class Args:
    num_envs: int = 4096
    """Sub-envs per step."""
    repeats: int = 1000
    """Timed calls of each kernel."""


def compiled_kernel():
    import numba

    @numba.njit
    def advance(M, lam, E, c1, c2, c3, h, x, u, out):  # noqa: N803 (the maths' names)
        z = np.empty(14)
        for k in range(x.shape[1]):
            for r in range(4):
                z[r] = x[r, k]
            for j in range(2):
                mu = c1[j] + c2[j] * u[j, k]
                e = math.exp(-h * mu)
                a_inf = c3[j] * u[j, k] / mu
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

    return advance


def main(args: Args) -> None:
    step = exact_step(PlantParams(), 0.01)
    rng = np.random.default_rng(0)
    x = np.zeros((6, args.num_envs))
    x[0] = rng.uniform(-0.1, 0.1, args.num_envs)
    u = rng.uniform(0, 1, (2, args.num_envs))
    out = np.empty_like(x)
    kernel = compiled_kernel()
    consts = (np.ascontiguousarray(step._affine_map), step.eigenvalues.copy(),
              np.exp(step.eigenvalues * step.dt), *(np.ascontiguousarray(c) for c in
                                                    step.activation_rates), step.dt)
    kernel(*consts, x, u, out)
    deviation = np.max(np.abs(out - step.advance_columns(x, u)))
    numpy_us = timeit.timeit(lambda: step.advance_columns(x, u), number=args.repeats)
    numba_us = timeit.timeit(lambda: kernel(*consts, x, u, out), number=args.repeats)
    scale = 1e6 / args.repeats
    print(f"N = {args.num_envs}: numpy columns {numpy_us * scale:.1f} us/step, "
          f"numba {numba_us * scale:.1f} us/step, ratio {numpy_us / numba_us:.2f}, "
          f"max deviation {deviation:.1e}")


if __name__ == "__main__":
    main(Args())
