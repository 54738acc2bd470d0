"""Train a controller by backpropagation through the exact plant (``mt_gym.jax.bptt``), export
it, and score it on the benchmark's cases without JAX.

Reads top to bottom: the settings, ``jax.jit(jax.vmap(make_train(config)))`` over the seeds
(the whole training, 3 s episodes through the exact step of eq. (14), in one program), the wall
time (compilation included, and apart), each export to an ``.npz`` loaded back as the numpy
:class:`mt_gym.controllers.MLPPolicy`, and the benchmark's runner
(:func:`mt_gym.benchmark.episodes.run_policy`) on the cases, with ``J / J*`` against the
optimal-control reference of ``--reference-csv``.

    python baselines/jax_bptt.py --linear-weight 10 --seeds 10 --out-dir mt_gym-results/jax_bptt
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

from mt_gym.benchmark.cases import benchmark_cases
from mt_gym.cost import BenchmarkCost
from mt_gym.jax.bptt import BPTTConfig, export_controller, make_train
from mt_gym.jax.starts import StartDistribution

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the scripts beside this one
from jax_ppo import parse_run, train_seeds  # noqa: E402
from policy_scores import optimal_costs, rescore, score, selection_optimal  # noqa: E402


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=500, help="gradient steps")
    parser.add_argument("--batch", type=int, default=128, help="start states per step")
    parser.add_argument("--learning-rate", type=float, default=3e-3, help="Adam's step size")
    parser.add_argument("--hidden", type=int, default=32, help="units of each tanh layer")
    parser.add_argument("--rest-error", type=float, default=0.13,
                        help="half-width [m] of the rest starts' uniform error")
    parser.add_argument("--linear-weight", type=float, default=0.0,
                        help="weight of the penalty on the network's bend from its linear "
                             "part near the target (mt_gym.jax.bptt.nonlinearity); 0: none")
    parser.add_argument("--linear-extent", type=float, nargs=6,
                        default=list(BPTTConfig.linear_extent),
                        help="half-widths (observation units) of the box where it is sampled")
    args = parse_run(parser, argv, "mt_gym-results/jax_bptt")
    if args.rescore:
        return rescore(Path(args.out_dir), Path(args.reference_csv), args.max_cases)
    config = BPTTConfig(iterations=args.iterations, batch=args.batch,
                        learning_rate=args.learning_rate, hidden=args.hidden,
                        starts=StartDistribution(rest_error=args.rest_error),
                        linear_weight=args.linear_weight,
                        linear_extent=tuple(args.linear_extent))
    train, _ = make_train(config)
    (thetas, losses), wall_s, compile_s = train_seeds(train, args.first_seed, args.seeds)
    print(f"{args.seeds} seed(s) x {args.iterations} iterations x {args.batch} episodes: "
          f"{wall_s:.1f} s ({compile_s:.1f} s compiling)", flush=True)

    out = Path(args.out_dir)
    cases = benchmark_cases()[:args.max_cases or None]
    optimal = optimal_costs(Path(args.reference_csv))
    selection = selection_optimal(BenchmarkCost())
    rows = []
    for i in range(args.seeds):
        seed = args.first_seed + i
        theta = jax.tree_util.tree_map(lambda a, i=i: a[i], thetas)
        path = export_controller(theta, out / f"jax-bptt_{seed}.npz")
        row = {"seed": seed, **score(path, "jax-bptt", seed, cases, BenchmarkCost(), optimal,
                                     selection),
               "loss_first": float(losses[i, 0]), "loss_last": float(losses[i, -1])}
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {"family": "jax-bptt", "seeds": args.seeds, "wall_s": wall_s,
               "compile_s": compile_s, "config": vars(args), "rows": rows,
               "device": str(jax.devices()[0])}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
