"""Train PPO on ``AgonistAntagonist-v0`` in one compiled JAX program, export it, score it.

Reads top to bottom: the settings, then ``jax.jit(jax.vmap(make_train(config)))`` over the
seeds (env, rollout and update in one program, :mod:`mt_gym.jax.ppo`), the wall time to the
trained policies (compilation included, and apart), each policy exported to an ``.npz``
(:func:`mt_gym.jax.ppo.export_policy`) and loaded back as the numpy
:class:`mt_gym.controllers.MLPPolicy`, then scored on the benchmark's cases by the
benchmark's own runner (:func:`mt_gym.benchmark.episodes.run_policy`, no JAX involved), with
``J / J*`` against the optimal-control reference of ``--reference-csv`` where it has the case.

    python baselines/jax_ppo.py --seeds 1 --timesteps 2000000 --out-dir mt_gym-results/jax_ppo
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np

from mt_gym.benchmark.cases import benchmark_cases
from mt_gym.cost import BenchmarkCost
from mt_gym.jax.ppo import PPOConfig, export_policy, make_train
from mt_gym.jax.starts import StartDistribution

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the scoring beside this script
from policy_scores import (  # noqa: E402
    add_output_arguments,
    optimal_costs,
    rescore,
    score,
    selection_optimal,
)


def add_scoring_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The flags both JAX training scripts share: :func:`add_output_arguments`, the seeds, and
    scoring again without training."""
    parser.add_argument("--seeds", type=int, default=1, help="seeds trained at once (vmap)")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed")
    add_output_arguments(parser, out)
    parser.add_argument("--rescore", action="store_true",
                        help="score the policies already in --out-dir again and rewrite their "
                             "scores in summary.json (no training)")


def parse_run(parser: argparse.ArgumentParser, argv: list[str] | None, out: str
              ) -> argparse.Namespace:
    """The script's arguments with :func:`add_scoring_arguments`' (``out`` the default
    ``--out-dir``), refused as :func:`refuse_existing` refuses them; JAX set to float64, which
    the env computes in."""
    add_scoring_arguments(parser, out)
    args = parser.parse_args(argv)
    refuse_existing(parser, args)
    jax.config.update("jax_enable_x64", True)
    return args


def refuse_existing(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """A usage error, before any training, if a run would replace the outputs of another
    without ``--overwrite`` (as every mt-gym command refuses)."""
    summary = Path(args.out_dir) / "summary.json"
    if summary.exists() and not (args.rescore or args.overwrite):
        parser.error(f"out_dir {args.out_dir} already holds summary.json; pass --overwrite to "
                     "replace it, or another --out-dir")


def train_seeds(train: Callable, first_seed: int, seeds: int) -> tuple[Any, float, float]:
    """``jax.jit(jax.vmap(train))`` over seeds ``first_seed, ...`` (seed ``s`` is
    ``jax.random.key(s)``, however many seeds train beside it): its outputs, the wall time to
    them and the compilation's part of it [s]."""
    keys = jax.vmap(jax.random.key)(np.arange(first_seed, first_seed + seeds))
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(train)).lower(keys).compile()
    compile_s = time.perf_counter() - start
    outputs = jax.block_until_ready(compiled(keys))
    return outputs, time.perf_counter() - start, compile_s


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=2_000_000, help="env steps per seed")
    parser.add_argument("--num-envs", type=int, default=64, help="envs per seed")
    parser.add_argument("--num-steps", type=int, default=64, help="rollout length")
    parser.add_argument("--epochs", type=int, default=10, help="epochs per update")
    parser.add_argument("--minibatches", type=int, default=16, help="minibatches per epoch")
    parser.add_argument("--learning-rate", type=float, default=3e-4, help="Adam's step size")
    parser.add_argument("--log-std-init", type=float, default=-1.0,
                        help="initial log standard deviation of the Gaussian on w")
    parser.add_argument("--reset-error", type=float, default=0.13,
                        help="half-width [m] of the start error")
    parser.add_argument("--band-bonus", type=float, default=0.05,
                        help="reward per step inside the 1 mm band")
    parser.add_argument("--abs-weight", type=float, default=0.1,
                        help="weight of |x1|/e_s in the shaping")
    parser.add_argument("--moving-fraction", type=float, default=0.0,
                        help="share of the episodes (after the first) that start moving, drawn "
                             "as the benchmark's random cases are (from JAX keys)")
    parser.add_argument("--residual", action="store_true",
                        help="the policy corrects the switched LQR (PPOConfig.residual); family "
                             "jax-ppo-residual")
    args = parse_run(parser, argv, "mt_gym-results/jax_ppo")
    if args.rescore:
        return rescore(Path(args.out_dir), Path(args.reference_csv), args.max_cases)
    config = PPOConfig(total_timesteps=args.timesteps, num_envs=args.num_envs,
                       num_steps=args.num_steps, update_epochs=args.epochs,
                       num_minibatches=args.minibatches, learning_rate=args.learning_rate,
                       log_std_init=args.log_std_init, reset_error=args.reset_error,
                       band_bonus=args.band_bonus, abs_weight=args.abs_weight,
                       residual=args.residual,
                       starts=StartDistribution(rest_fraction=1.0 - args.moving_fraction,
                                                rest_error=args.reset_error)
                       if args.moving_fraction else None)
    family = "jax-ppo-residual" if args.residual else "jax-ppo"
    (nets, stats, metrics), wall_s, compile_s = train_seeds(make_train(config), args.first_seed,
                                                            args.seeds)
    print(f"{args.seeds} seed(s) x {config.num_updates * config.num_envs * config.num_steps} "
          f"steps: {wall_s:.1f} s to the policies ({compile_s:.1f} s compiling)", flush=True)

    out = Path(args.out_dir)
    cases = benchmark_cases()
    if args.max_cases:
        cases = cases[:args.max_cases]
    cost = BenchmarkCost()
    optimal = optimal_costs(Path(args.reference_csv))
    selection = selection_optimal(cost)
    rows = []
    for i in range(args.seeds):
        seed = args.first_seed + i
        net = jax.tree_util.tree_map(lambda a, i=i: a[i], nets)
        path = export_policy(net, tuple(s[i] for s in stats), out / f"{family}_{seed}.npz",
                             residual=args.residual)
        row = {"seed": seed, **score(path, family, seed, cases, cost, optimal, selection),
               "final_return": float(metrics["return"][i, -1]),
               "final_terminated": float(metrics["terminated"][i, -1])}
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {"family": family, "seeds": args.seeds,
               "timesteps_per_seed": config.num_updates * config.num_envs * config.num_steps,
               "wall_s": wall_s, "compile_s": compile_s,
               "config": vars(args), "rows": rows, "device": str(jax.devices()[0])}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
