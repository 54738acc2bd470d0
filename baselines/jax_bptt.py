"""Train a controller by backpropagation through the exact plant (``mt_gym.jax.bptt``), export
it, and score it on the benchmark's cases without JAX.

Reads top to bottom: the settings, ``jax.jit(make_train(config))`` (the whole training, 3 s
episodes through the exact step of eq. (14), in one program), the wall time (compilation
included, and apart), the export to an ``.npz`` loaded back as the numpy
:class:`mt_gym.controllers.MLPPolicy`, and the benchmark's runner
(:func:`mt_gym.benchmark.episodes.run_policy`) on the cases, with ``J / J*`` against the
optimal-control reference of ``--reference-csv``.

    python baselines/jax_bptt.py --iterations 500 --out-dir mt_gym-results/jax_bptt
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

from mt_gym.benchmark.cases import benchmark_cases
from mt_gym.cost import BenchmarkCost

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the PPO script beside this one
from jax_ppo import add_scoring_arguments, optimal_costs, refuse_existing, score  # noqa: E402


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=500, help="gradient steps")
    parser.add_argument("--batch", type=int, default=128, help="start states per step")
    parser.add_argument("--learning-rate", type=float, default=3e-3, help="Adam's step size")
    parser.add_argument("--seed", type=int, default=0, help="the seed")
    add_scoring_arguments(parser, "mt_gym-results/jax_bptt")
    args = parser.parse_args(argv)
    refuse_existing(parser, args)
    out = Path(args.out_dir)
    cases = benchmark_cases()[:args.max_cases or None]
    optimal = optimal_costs(Path(args.reference_csv))
    if args.rescore:
        summary = json.loads((out / "summary.json").read_text())
        summary.update(score(out / f"jax-bptt_{summary['seed']}.npz", "jax-bptt",
                             summary["seed"], cases, BenchmarkCost(), optimal))
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    jax.config.update("jax_enable_x64", True)
    from mt_gym.jax.bptt import BPTTConfig, export_controller, make_train

    config = BPTTConfig(iterations=args.iterations, batch=args.batch,
                        learning_rate=args.learning_rate)
    train, _ = make_train(config)
    key = jax.random.key(args.seed)
    start = time.perf_counter()
    compiled = jax.jit(train).lower(key).compile()
    compile_s = time.perf_counter() - start
    theta, losses = jax.block_until_ready(compiled(key))
    wall_s = time.perf_counter() - start
    print(f"{args.iterations} iterations x {args.batch} episodes: {wall_s:.1f} s "
          f"({compile_s:.1f} s compiling); mean log J {float(losses[0]):.3f} -> "
          f"{float(losses[-1]):.3f}", flush=True)

    path = export_controller(theta, out / f"jax-bptt_{args.seed}.npz")
    summary = {"seed": args.seed, "wall_s": wall_s, "compile_s": compile_s,
               **score(path, "jax-bptt", args.seed, cases, BenchmarkCost(), optimal),
               "loss_first": float(losses[0]), "loss_last": float(losses[-1]),
               "config": vars(args), "device": str(jax.devices()[0])}
    print(json.dumps(summary), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
