"""How fast the env steps and trains, against Gymnasium's own envs (``mt-gym bench-env``).

Every contestant runs in the same process, interleaved, for several repeats; the report gives
the median steps/s of each and the median of the per-repeat ratios, since only ratios measured
side by side mean anything on a shared machine. Results go to ``speed.json`` and ``speed.md``
(atomically) and, with ``--update-readme``, to the README block ``<!-- speed:start -->``.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .ids import ENV_ID
from .outputs import RESULTS_ROOT, ReportOptions, replace_marked_block, write_text_atomic
from .plant import PlantParams, compiled, exact_step
from .record_paths import recorded_path

__all__ = ["ALL_VARIANTS", "JAX_ROW", "NOISE_ROW", "ONE_VARIANT", "PLAIN_ROW", "SpeedArgs",
           "THREADS_ROW", "render_markdown", "run"]


#: The files a run writes into its out_dir.
OUTPUTS = ("speed.json", "speed.md")


@dataclass
class SpeedArgs(ReportOptions):
    """Settings of one speed benchmark."""

    out_dir: str = f"{RESULTS_ROOT}/speed"
    """Output folder for speed.json and speed.md."""
    repeats: int = 5
    """Interleaved repeats per measurement; the report takes medians."""
    single_steps: int = 20_000
    """Steps per repeat of each single env."""
    vector_sizes: tuple[int, ...] = (1, 64, 1024, 4096)
    """Numbers of sub-envs for the vector-env comparison."""
    vector_env_steps: int = 400_000
    """Env-steps (sub-envs x steps) per repeat of each vector env; at least 20 steps."""
    sync_max_envs: int = 1024
    """Largest N at which SyncVectorEnv (one Python env per sub-env) is timed."""
    large_envs: int = 65536
    """N of the large-batch comparison of the native vector env (and the JAX env)."""
    variant_envs: int = 4096
    """N of the every-variant-on against plain comparison."""
    train_sizes: tuple[int, ...] = (8, 64)
    """Numbers of envs for the PPO training-throughput comparison (needs stable-baselines3)."""
    train_steps: int = 16_384
    """PPO timesteps per repeat of each training run."""
    seed: int = 0
    results: dict[str, Any] = field(default_factory=dict, repr=False)


#: The JAX env's row (:mod:`mt_gym.jax.bench`).
JAX_ROW = f"{ENV_ID} in JAX (jit, vmap), float64"


def _jax_contestant() -> Callable[[int, int, int], tuple[Callable[[], float], float]] | None:
    """:func:`mt_gym.jax.bench.vector_contestant`, or None without the jax extra."""
    try:
        from .jax.bench import vector_contestant
    except ImportError:
        return None
    return vector_contestant


def _rate(n: int, run: Callable[[], object]) -> float:
    start = time.perf_counter()
    run()
    return n / (time.perf_counter() - start)


def _single_env(env_id: str, steps: int, seed: int, **kwargs: Any) -> Callable[[], float]:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]

    def run() -> None:
        for k in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[k % 1000])
            if terminated or truncated:
                env.reset()

    return lambda: _rate(steps, run)


def _vector_env(make: Callable[[], Any], n_envs: int, env_steps: int, seed: int) -> Callable[[], float]:
    venv = make()
    venv.reset(seed=seed)
    venv.action_space.seed(seed)
    actions = [venv.action_space.sample() for _ in range(16)]
    steps = max(env_steps // n_envs, 20)

    def run() -> None:
        for k in range(steps):
            venv.step(actions[k % 16])

    return lambda: _rate(steps * n_envs, run)


def _raw_step(n_envs: int, env_steps: int, seed: int) -> Callable[[], float]:
    """The exact step alone, in the vector env's column layout: the physics' own ceiling."""
    stepper = exact_step(PlantParams(), 0.01)
    rng = np.random.default_rng(seed)
    x = np.zeros((6, n_envs))
    x[0] = rng.uniform(-0.1, 0.1, n_envs)
    u = rng.uniform(0, 1, (16, 2, n_envs))
    steps = max(env_steps // n_envs, 20)

    def run() -> None:
        for k in range(steps):
            stepper.advance_columns(x, u[k % 16])

    return lambda: _rate(steps * n_envs, run)


#: Every variant of the env on at once (the registered tracking task's start error, so that the
#: reference fits in the feasible range).
ALL_VARIANTS: dict[str, Any] = {
    "reset_error": 0.05, "reference": {"kind": "random"}, "randomization": True,
    "disturbance": {"kind": "noise", "magnitude": 1.0}, "observation_noise": 0.01,
    "observation_delay": 2,
}
#: The vector table's row of the native env on 2 threads, in records made while the kernel had
#: helper threads (rendered as they were).
THREADS_ROW = f"{ENV_ID} native, 2 threads"
#: The variants table's row of the plain env, which its ratios compare with.
PLAIN_ROW = f"{ENV_ID} native, plain"
#: The variants table's row of :func:`_normal_draws`.
NOISE_ROW = "its noise's normal numbers alone (one numpy call)"
#: Each variant of :data:`ALL_VARIANTS` on its own, with the same start error.
ONE_VARIANT: dict[str, dict[str, Any]] = {
    key: {"reset_error": ALL_VARIANTS["reset_error"], key: value}
    for key, value in ALL_VARIANTS.items() if key != "reset_error"
}


def _normal_draws(n_envs: int, env_steps: int, seed: int) -> Callable[[], float]:
    """Only the normal numbers of a step with every variant on (``Variants.noise_width`` a
    sub-env), drawn by one numpy call: what numpy's normal generator costs for them. The env
    draws the same count, from each sub-env's own generator in blocks, besides its step."""
    from .envs.vector import AgonistAntagonistVectorEnv

    width = AgonistAntagonistVectorEnv(1, **ALL_VARIANTS).variants.noise_width
    rng = np.random.default_rng(seed)
    out = np.empty((n_envs, width))
    steps = max(env_steps // n_envs, 20)

    def run() -> None:
        for _ in range(steps):
            rng.standard_normal(out=out)

    return lambda: _rate(steps * n_envs, run)


def _reference_loop(n_envs: int, env_steps: int, seed: int) -> Callable[[], float] | None:
    """The compiled task loop of the vector env run back to back in C, no Python between the
    steps (``reference_loop`` of ``mt_gym/_speed_loop.c``, an extension of its own that only
    this benchmark loads): the fastest this exact step and task run on this machine, against
    which the env's own rate is a fraction. None without the compiled modules."""
    from .envs import compiled as env_compiled

    module = env_compiled.kernel()
    try:
        from . import _speed_loop
    except ImportError:
        return None
    if module is None:
        return None
    from .envs.columns import CompiledTask
    from .envs.vector import AgonistAntagonistVectorEnv, BlockDraws

    env = AgonistAntagonistVectorEnv(n_envs)
    task = CompiledTask(env.config, module, n_envs)
    rng = np.random.default_rng(seed)
    block = BlockDraws.block_size(n_envs)  # as many start errors per sub-env as the env's
    draws = rng.uniform(-0.1, 0.1, (n_envs, block))
    used = np.zeros(n_envs, dtype=np.int64)
    x = np.zeros((6, n_envs))
    x[0] = draws[:, 0]
    y = np.zeros((6, n_envs))
    actions = rng.uniform(0, 1, (16, n_envs, 2)).astype(np.float32)
    restart, steps = np.zeros(n_envs, dtype=bool), np.zeros(n_envs, dtype=np.int64)
    obs = np.empty((6, n_envs), dtype=np.float32)
    costs, reward, charge = np.empty((3, n_envs)), np.empty(n_envs), np.empty(n_envs)
    terminated, truncated = np.empty(n_envs, dtype=bool), np.empty(n_envs, dtype=bool)
    count = max(env_steps // n_envs, 20)

    def run() -> None:
        _speed_loop.reference_loop(task.constants, x, y, actions, restart, draws, block, used,
                                   steps, env.max_episode_steps, obs, costs, reward, charge,
                                   terminated, truncated, n_envs, count)

    return lambda: _rate(count * n_envs, run)


def _ppo(vec_env: Any, timesteps: int, seed: int) -> Callable[[], float]:
    from stable_baselines3 import PPO

    n = vec_env.num_envs
    model = PPO("MlpPolicy", vec_env, n_steps=max(2048 // n, 16), batch_size=256, n_epochs=4,
                seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=n * model.n_steps)  # warm-up: first rollout, first update
    return lambda: _rate(timesteps, lambda: model.learn(timesteps, reset_num_timesteps=False))


def _measure(contestants: dict[str, Callable[[], float]], repeats: int) -> dict[str, list[float]]:
    """``repeats`` timed runs of each contestant, interleaved, after one untimed run of each:
    an env's first steps get the memory of their arrays from the system (page faults), until
    malloc settles on reusing it, and here that made two threads measure slower than one at
    65536 sub-envs; a training run, millions of steps long, sees only the steady state."""
    for timed in contestants.values():
        timed()
    rates: dict[str, list[float]] = {name: [] for name in contestants}
    for _ in range(repeats):
        for name, timed in contestants.items():
            rates[name].append(timed())
    return rates


def _summary(rates: dict[str, list[float]], ours: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, values in rates.items():
        out[name] = {"median_steps_per_s": statistics.median(values), "repeats": values}
        if name != ours:
            ratios = [a / b for a, b in zip(rates[ours], values, strict=True)]
            out[name]["ours_over_this"] = statistics.median(ratios)
            out[name]["ratio_range"] = [min(ratios), max(ratios)]
    return out


def run(args: SpeedArgs) -> dict[str, Any]:
    """Run every measurement of :class:`SpeedArgs` and write the report; returns the results."""
    args.refuse_existing(OUTPUTS)
    import torch

    torch.set_num_threads(1)  # the comparison is of env cost, not of BLAS threads
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "gymnasium": gym.__version__, "processor": platform.processor() or "unknown",
                    "step": compiled.status()},
        "settings": {k: (recorded_path(v) if k in ("out_dir", "update_readme") else v)
                     for k, v in asdict(args).items() if k != "results"},
    }
    single = {
        ENV_ID: _single_env(ENV_ID, args.single_steps, args.seed),
        "Pendulum-v1": _single_env("Pendulum-v1", args.single_steps, args.seed),
        "CartPole-v1": _single_env("CartPole-v1", args.single_steps, args.seed),
    }
    results["single"] = _summary(_measure(single, args.repeats), ENV_ID)

    results["vector"] = {}
    # the JAX env (extra jax) beside the native one from N = 1024 on, its compilation apart
    jax_contestant = _jax_contestant()
    results["jax_compile_s"] = {} if jax_contestant is not None else \
        "skipped: JAX is not installed (extra jax)"
    for n in args.vector_sizes:
        contestants = {
            f"{ENV_ID} native": _vector_env(partial(gym.make_vec, ENV_ID, num_envs=n), n,
                                            args.vector_env_steps, args.seed),
            "CartPoleVectorEnv": _vector_env(
                partial(gym.make_vec, "CartPole-v1", num_envs=n,
                        vectorization_mode="vector_entry_point"),
                n, args.vector_env_steps, args.seed),
            "raw exact step": _raw_step(n, args.vector_env_steps, args.seed),
        }
        limit = _reference_loop(n, args.vector_env_steps, args.seed)
        if limit is not None:
            contestants["fused C loop (limit)"] = limit
        if n >= 1024 and jax_contestant is not None:
            contestants[JAX_ROW], results["jax_compile_s"][str(n)] = jax_contestant(
                n, args.vector_env_steps, args.seed)
        if n <= args.sync_max_envs:
            contestants[f"SyncVectorEnv({ENV_ID})"] = _vector_env(
                partial(gym.make_vec, ENV_ID, num_envs=n, vectorization_mode="sync"), n,
                min(args.vector_env_steps, 40 * n), args.seed)
        results["vector"][str(n)] = _summary(
            _measure(contestants, args.repeats), f"{ENV_ID} native")

    n = args.large_envs
    large = {f"{ENV_ID} native": _vector_env(partial(gym.make_vec, ENV_ID, num_envs=n), n,
                                             args.vector_env_steps * 4, args.seed)}
    if jax_contestant is not None:
        large[JAX_ROW], results["jax_compile_s"][str(n)] = jax_contestant(
            n, args.vector_env_steps * 4, args.seed)
    results["large"] = {str(n): _summary(_measure(large, args.repeats), next(iter(large)))}

    n = args.variant_envs
    variants = {
        f"{ENV_ID} native, every variant on": _vector_env(
            lambda: gym.make_vec(ENV_ID, num_envs=n, **ALL_VARIANTS), n,
            args.vector_env_steps // 4, args.seed),
        **{f"{ENV_ID} native, only {key}": _vector_env(
            partial(gym.make_vec, ENV_ID, num_envs=n, **kwargs), n,
            args.vector_env_steps // 4, args.seed) for key, kwargs in ONE_VARIANT.items()},
        PLAIN_ROW: _vector_env(
            lambda: gym.make_vec(ENV_ID, num_envs=n), n, args.vector_env_steps, args.seed),
        NOISE_ROW:
            _normal_draws(n, args.vector_env_steps, args.seed),
    }
    results["variants"] = {str(n): _summary(_measure(variants, args.repeats),
                                            next(iter(variants)))}

    results["training"] = {}
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from .rl.sb3_vec_env import SB3VecEnv
    except ImportError:
        results["training"] = "skipped: stable-baselines3 is not installed (extra rl)"
    else:
        bound = np.ones(2, dtype=np.float32)
        for n in args.train_sizes:
            contestants = {
                "PPO on SB3VecEnv (native)": _ppo(SB3VecEnv(n, rescale_actions=True),
                                                  args.train_steps, args.seed),
                "PPO on DummyVecEnv": _ppo(DummyVecEnv([
                    lambda: gym.wrappers.RescaleAction(gym.make(ENV_ID), -bound, bound)
                ] * n), args.train_steps, args.seed),
            }
            results["training"][str(n)] = _summary(
                _measure(contestants, args.repeats), "PPO on SB3VecEnv (native)")

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "speed.json", json.dumps(results, indent=2) + "\n")
    report = render_markdown(results)
    write_text_atomic(out / "speed.md", report)
    if args.update_readme:
        replace_marked_block(args.update_readme, "speed", report)
    return results


def _ratio(row: dict[str, Any]) -> str:
    """The median ratio and, after several repeats, the range of the per-repeat ratios."""
    if "ours_over_this" not in row:
        return ""
    low, high = row.get("ratio_range", (row["ours_over_this"],) * 2)
    spread = f" ({low:.2f}–{high:.2f})" if len(row["repeats"]) > 1 else ""
    return f"{row['ours_over_this']:.2f}{spread}"


def _fmt(rate: float) -> str:
    return f"{rate / 1e6:.2f}M" if rate >= 1e6 else f"{rate / 1e3:.1f}k"


def _noise_bound(variants: dict[str, Any]) -> list[str]:
    """The sentence under the variants table: the ratio to the plain env that the noise's
    normal numbers alone leave, from the medians of that table."""
    lines = []
    for n, table in variants.items():
        plain = table[PLAIN_ROW]["median_steps_per_s"]
        noise = table[NOISE_ROW]["median_steps_per_s"]
        lines += ["", f"At N = {n} numpy's normal generator alone takes {plain / noise:.2f} "
                  f"plain steps' time for the noise of a step, so an env step that draws "
                  f"them and then steps reaches at most {1 / (1 + plain / noise):.2f} of "
                  f"the plain env's rate."]
    return lines


def _threads_over_cartpole(vector: dict[str, Any]) -> list[str]:
    """The sentence under the vector table, in records made while the kernel had helper
    threads: the native env on them against ``CartPoleVectorEnv`` (which has none), per repeat
    of the same run, where both were timed."""
    lines = []
    for n, table in vector.items():
        threaded = table.get(THREADS_ROW)
        if threaded is None or "CartPoleVectorEnv" not in table:
            continue
        ratios = sorted(a / b for a, b in zip(threaded["repeats"],
                                              table["CartPoleVectorEnv"]["repeats"], strict=True))
        lines += ["", f"At N = {n} the native env with 2 threads (helper threads of the "
                  f"compiled loop; `CartPoleVectorEnv` has none) runs "
                  f"{statistics.median(ratios):.2f} ({ratios[0]:.2f}–{ratios[-1]:.2f}) times "
                  f"as many env-steps/s as `CartPoleVectorEnv`."]
    return lines


def _thread_split(splits: dict[str, dict[str, Any]]) -> list[str]:
    """Sentences from the kernel's pool statistics of the native env on 2 threads and on 1, per
    N, in records made while the kernel had helper threads: the helper's share of the columns,
    and each thread's time per column against the 1-thread env's."""
    lines = []
    for n, split in splits.items():
        two, one = split["two"], split["one"]
        if not two.get("helper_columns") or not two.get("caller_columns") \
                or not one.get("caller_columns"):
            continue
        per_column = one["caller_ns"] / one["caller_columns"]
        share = two["helper_columns"] / (two["helper_columns"] + two["caller_columns"])
        caller = two["caller_ns"] / two["caller_columns"] / per_column
        helper = two["helper_ns"] / two["helper_columns"] / per_column
        lines += ["", f"At N = {n}, in the runs of `{split['rows'][0]}` the helper thread ran "
                  f"{100 * share:.0f} % of the columns, and a column took {caller:.2f} (calling "
                  f"thread) and {helper:.2f} (helper) times as long as in `{split['rows'][1]}` "
                  "(the kernel's pool statistics, `mt_gym.plant.compiled.pool_stats`): two "
                  "threads that each take one thread's time per column run at twice its rate; "
                  "where each takes about twice as long, they share one core's execution units."]
    return lines


def render_markdown(results: dict[str, Any]) -> str:
    """The report as Markdown tables (also the README block)."""
    s = results["settings"]
    lines = [
        f"Measured by `mt-gym bench-env` ({s['repeats']} interleaved repeats after one "
        f"untimed run each, medians; "
        f"Python {results['machine']['python']}, numpy {results['machine']['numpy']}, "
        f"Gymnasium {results['machine']['gymnasium']}; {results['machine']['step']}). Ratios "
        "are ours / theirs: the median of the per-repeat ratios (their range).",
        "",
        "| single env via `gym.make`, random actions | steps/s | ours / this |",
        "|---|---|---|",
    ]
    for name, row in results["single"].items():
        ratio = _ratio(row)
        lines.append(f"| {name} | {_fmt(row['median_steps_per_s'])} | {ratio} |")
    lines += ["", "| N | contestant | env-steps/s | ours / this |", "|---|---|---|---|"]
    for n, table in results["vector"].items():
        for name, row in table.items():
            ratio = _ratio(row)
            lines.append(f"| {n} | {name} | {_fmt(row['median_steps_per_s'])} | {ratio} |")
    compile_s = results.get("jax_compile_s", {})
    if isinstance(compile_s, dict) and compile_s:
        times = ", ".join(f"{t:.2f} s at N = {n}" for n, t in compile_s.items())
        lines += ["", f"The JAX env's compilation, not in its rate: {times}."]
    lines += _threads_over_cartpole(results["vector"])
    lines += _thread_split(results.get("pool", {}).get("vector", {}))
    for key, title in (("threads", "threads"), ("large", "large batch"), ("variants", "variants")):
        if key not in results:  # records before and after the helper threads went
            continue
        lines += ["", f"| N | {title} | env-steps/s | ours / this |", "|---|---|---|---|"]
        for n, table in results[key].items():
            for name, row in table.items():
                ratio = _ratio(row)
                lines.append(f"| {n} | {name} | {_fmt(row['median_steps_per_s'])} | {ratio} |")
        if key == "threads":
            lines += _thread_split(results.get("pool", {}).get("threads", {}))
    lines += _noise_bound(results["variants"])
    if isinstance(results["training"], dict):
        lines += ["", "| N | PPO training | steps/s | ours / this |", "|---|---|---|---|"]
        for n, table in results["training"].items():
            for name, row in table.items():
                ratio = _ratio(row)
                lines.append(f"| {n} | {name} | {_fmt(row['median_steps_per_s'])} | {ratio} |")
    else:
        lines += ["", f"Training throughput {results['training']}."]
    return "\n".join(lines) + "\n"
