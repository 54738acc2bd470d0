"""Behaviour cloning and DAgger from the optimal-control solutions (``mt_gym.rl.imitation``),
exported to numpy and scored on the benchmark's cases.

Reads top to bottom: the demonstrations (the optimum from each training start, solved once and
cached in ``--demonstrations``; as a Minari dataset with ``--minari-dir``), then per seed
behaviour cloning and the DAgger rounds (the expert solving from states the student visited,
cached in ``--label-cache``), each round's student exported to an ``.npz`` loaded back as
:class:`mt_gym.controllers.MLPPolicy` and scored on the selection set (where settings are
chosen) and on the benchmark's cases. Behaviour cloning alone is the family ``bc``
(``bc_{seed}.npz``), its DAgger continuation ``dagger`` (``dagger_{seed}.npz``, and the SB3
model ``dagger_{seed}.zip`` that plain stable-baselines3 loads as ``PPO.load``).

    python baselines/imitation.py --seeds 10 --out-dir mt_gym-results/imitation
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mt_gym.benchmark.cases import benchmark_cases
from mt_gym.cost import BenchmarkCost
from mt_gym.optimal import solve_batch
from mt_gym.optimal.demonstrations import write_dataset
from mt_gym.rl.imitation import (
    IMITATION_SEED,
    DAggerConfig,
    OptimalExpert,
    dagger,
    export_student,
    training_starts,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the scoring beside this script
from policy_scores import add_output_arguments, optimal_costs, score, selection_optimal  # noqa: E402

FAMILIES = ("bc", "dagger")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1,
                        help="seeds, trained one after another (0: the demonstrations only)")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed")
    parser.add_argument("--starts", type=int, default=192, help="demonstrations (training starts)")
    parser.add_argument("--demonstrations", default="",
                        help="cache of the demonstrations' solves, read and written where a "
                             "solve is missing (default: OUT_DIR/demonstrations)")
    parser.add_argument("--minari-dir", default="",
                        help="also write the demonstrations as a Minari dataset under this "
                             "folder ('' for none)")
    parser.add_argument("--iterations", type=int, default=DAggerConfig.iterations,
                        help="DAgger rounds after behaviour cloning")
    parser.add_argument("--episodes", type=int, default=DAggerConfig.episodes,
                        help="student roll-outs per round")
    parser.add_argument("--epochs", type=int, default=DAggerConfig.epochs,
                        help="epochs of behaviour cloning")
    parser.add_argument("--refit-epochs", type=int, default=DAggerConfig.refit_epochs,
                        help="epochs of each round's fit")
    add_output_arguments(parser, "mt_gym-results/imitation")
    parser.add_argument("--label-cache", default="",
                        help="cache of the expert's labels (default: OUT_DIR/expert_cache)")
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # small networks: a second thread only contends with the solver
    out = Path(args.out_dir)
    if args.seeds and any((out / f / "summary.json").exists() for f in FAMILIES) \
            and not args.overwrite:
        parser.error(f"out_dir {args.out_dir} already holds a summary.json; pass --overwrite "
                     "to replace it, or another --out-dir")

    # the demonstrations: solved once, cached, shared by every seed
    expert = OptimalExpert(cache_dir=args.label_cache or out / "expert_cache")
    starts = training_starts(args.starts, IMITATION_SEED, expert.problem.params)
    demos = solve_batch(list(starts), expert.problem, cache_dir=args.demonstrations or out / "demonstrations",
                        progress=False)
    demos_s = sum(r.solve_time for r in demos)
    print(f"{sum(r.success for r in demos)} of {len(demos)} demonstrations solved "
          f"({demos_s:.1f} s of IPOPT)", flush=True)
    if args.minari_dir:
        dataset = write_dataset(demos, args.minari_dir, IMITATION_SEED)
        print(f"Minari dataset {dataset.spec.dataset_id}: {dataset.total_episodes} episodes, "
              f"{dataset.total_steps} steps, under {args.minari_dir}", flush=True)
    if not args.seeds:  # the demonstrations (and their dataset) only
        return {}

    cost = BenchmarkCost()
    cases = benchmark_cases()[:args.max_cases or None]
    optimal = optimal_costs(Path(args.reference_csv))
    selection = selection_optimal(cost)
    config = DAggerConfig(iterations=args.iterations, episodes=args.episodes,
                          epochs=args.epochs, refit_epochs=args.refit_epochs)
    rows: dict[str, list[dict]] = {f: [] for f in FAMILIES}
    wall: dict[str, float] = {f: 0.0 for f in FAMILIES}
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        start = time.perf_counter()
        rounds: list[dict] = []

        def scored(k: int, model: object, record: dict, seed: int = seed,
                   start: float = start, rounds: list[dict] = rounds) -> None:
            record["wall_s"] = time.perf_counter() - start  # before scoring, which is not training
            family = "bc" if k == 0 else "dagger"
            path = export_student(model).save(out / family / f"{family}_{seed}.npz")
            if family == "dagger":
                model.save(out / family / f"dagger_{seed}.zip")  # type: ignore[attr-defined]
            record.update(score(path, family, seed, cases, cost, optimal, selection))
            rounds.append(record)
            print(json.dumps({"seed": seed, **record}), flush=True)

        dagger(seed, demos, expert, config, on_round=scored)
        for family, record in (("bc", rounds[0]), ("dagger", rounds[-1])):
            rows[family].append({"seed": seed, **record, "rounds": rounds})
            wall[family] += record["wall_s"]
    summaries = {}
    for family in FAMILIES:
        summaries[family] = {
            "family": family, "seeds": args.seeds,
            # each seed's share: its own fits and expert solves, and the demonstrations' IPOPT
            # time over the seeds that share them
            "wall_s": wall[family] + demos_s, "demonstrations_s": demos_s,
            "config": vars(args), "rows": rows[family]}
        (out / family).mkdir(parents=True, exist_ok=True)
        (out / family / "summary.json").write_text(json.dumps(summaries[family], indent=2))
    return summaries


if __name__ == "__main__":
    main()
