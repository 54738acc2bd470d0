"""Env-steps per second of the JAX env (``mt_gym.jax``) beside the native vector env, same run.

Both step ``N`` copies of ``AgonistAntagonist-v0`` with their autoresets under the same
excitations: the native :class:`mt_gym.envs.AgonistAntagonistVectorEnv` (compiled kernel where
built) by ``step`` calls, the JAX env by one ``jax.jit`` of a ``lax.scan`` over ``vmap(step)``
(compilation timed apart, then the median of ``--repeats`` runs). Prints a table and writes
``jax_bench_env.json``; reports the JAX device, so the same script measures a GPU where one is.

    python baselines/jax_bench_env.py --sizes 4096 65536 --steps 200
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jax
import numpy as np

from mt_gym.envs import AgonistAntagonistVectorEnv
from mt_gym.ids import ENV_ID


def native_rate(n: int, steps: int, repeats: int) -> float:
    env = AgonistAntagonistVectorEnv(num_envs=n)
    env.reset(seed=0)
    actions = np.full((n, 2), 0.1, dtype=np.float32)
    actions[:, 1] = 0.12  # a slow drift: episodes end by termination and by truncation
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        times.append(time.perf_counter() - start)
    return n * steps / float(np.median(times))


def jax_rate(n: int, steps: int, repeats: int, impl: str) -> tuple[float, float]:
    import jax.numpy as jnp

    from mt_gym.jax import make

    env, params = make(ENV_ID)
    u = jnp.broadcast_to(jnp.array([0.1, 0.12]), (n, 2))

    def run(key):
        _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, n), params)

        def body(carry, k):
            state, total = carry
            _, state, reward, _, _ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(k, n), state, u, params)
            return (state, total + reward.sum()), None

        (state, total), _ = jax.lax.scan(body, (state, 0.0), jax.random.split(key, steps))
        return total

    start = time.perf_counter()
    compiled = jax.jit(run).lower(jax.random.key(0, impl=impl)).compile()
    compile_s = time.perf_counter() - start
    times = []
    for r in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(jax.random.key(r, impl=impl)))
        times.append(time.perf_counter() - start)
    return n * steps / float(np.median(times)), compile_s


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4096, 65536], help="N")
    parser.add_argument("--steps", type=int, default=200, help="steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="runs; the median is reported")
    parser.add_argument("--no-native", action="store_true", help="JAX only (a GPU machine)")
    parser.add_argument("--key-impl", nargs="+", default=["threefry2x32", "unsafe_rbg"],
                        help="JAX PRNG implementations to measure (the env draws from the "
                             "keys it is given, so the key type is the user's choice)")
    parser.add_argument("--out-dir", default="mt_gym-results/speed", help="output folder")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the jax_bench_env.json that --out-dir holds (refused without it)")
    args = parser.parse_args(argv)
    if (Path(args.out_dir) / "jax_bench_env.json").exists() and not args.overwrite:
        parser.error(f"out_dir {args.out_dir} already holds jax_bench_env.json; pass --overwrite "
                     "to replace it, or another --out-dir")
    jax.config.update("jax_enable_x64", True)
    rows = []
    for n in args.sizes:
        native = None if args.no_native else native_rate(n, args.steps, args.repeats)
        for impl in args.key_impl:
            rate, compile_s = jax_rate(n, args.steps, args.repeats, impl)
            rows.append({"N": n, "key_impl": impl, "jax_steps_per_s": rate,
                         "jax_compile_s": compile_s, "native_steps_per_s": native,
                         "jax_over_native": None if native is None else rate / native})
    device = str(jax.devices()[0])
    print(f"JAX device: {device}; CPU: {platform.processor() or platform.machine()}")
    print("| N | JAX keys | JAX env-steps/s | compile [s] | native env-steps/s | JAX / native |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        native = "–" if r["native_steps_per_s"] is None else f"{r['native_steps_per_s']:.3g}"
        ratio = "–" if r["jax_over_native"] is None else f"{r['jax_over_native']:.2f}"
        print(f"| {r['N']} | {r['key_impl']} | {r['jax_steps_per_s']:.3g} | "
              f"{r['jax_compile_s']:.2f} | {native} | {ratio} |")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "jax_bench_env.json").write_text(json.dumps({"device": device, "rows": rows},
                                                       indent=2))
    return rows


if __name__ == "__main__":
    main()
