"""``mt-gym demo``: the paper's case side by side, scored as the benchmark scores it: the
paper's tanh-PD law with mt_gym's gains at the 1 ms they need, the switched LQR, the best shipped
agent and the optimal-control
reference J* (read from the committed cache; the best local optimum IPOPT found, not a proven
global minimum). Prints the table, writes the figure and an animation, and shows the PD at
1 ms against the env's 10 ms over a longer horizon (:mod:`mt_gym.benchmark.paper_case`)."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..benchmark.cases import PAPER_ERROR
from ..benchmark.episodes import ControllerRun, make_scoring_env
from ..benchmark.learned import SHIPPED_AGENTS, ScoredAgent
from ..benchmark.paper_case import paper_case_runs, paper_case_table
from ..checks import require_positive
from ..controllers import CoarseControlPeriodWarning, SwitchedTanhPD
from ..evaluation import Trajectory, rollout
from ..ids import ENV_ID
from ..outputs import RESULTS_ROOT, OutputOptions, save_figure
from .args import parse_dataclass

__all__ = ["DemoConfig", "main"]


#: The files the demo writes into its out_dir.
OUTPUTS = ("paper_case.png", "pd_rollout.png", "paper_case.gif")


@dataclass
class DemoConfig(OutputOptions):
    """The flags of ``mt-gym demo``."""

    out_dir: str = f"{RESULTS_ROOT}/demo"
    """output folder (results/demo holds the committed copies that the README shows)"""
    agents_dir: str = SHIPPED_AGENTS
    """folder of the agent: 'shipped' for those installed with mt_gym"""
    agent: str = f"ppo/{ENV_ID}_31"
    """agent shown, {algo}/{env}_{seed} in agents_dir (ppo-residual-track-31: the benchmark's
    best shipped agent, results/benchmark/summary.json); '' for none"""
    optimal_cache: str = "results/benchmark/optimal_cache"
    """cache of mt_gym.optimal that J* is read from, never written ('' leaves J* out)"""
    horizon: float = 30.0
    """length of the PD's 1 ms against 10 ms comparison [s]"""
    gif: bool = True
    """write the animation (--no-gif skips it)"""

    def __post_init__(self) -> None:
        require_positive("horizon", self.horizon)


def _load_agent(config: DemoConfig) -> list[ScoredAgent]:
    """The agent of ``config`` (none, with a one-line note, without the ``rl`` extra)."""
    if not config.agent:
        return []
    try:
        from ..rl.loading import load_agent
        from ..rl.zoo import resolve_agents_dir
    except ImportError as exc:
        print(f"no agent row: {exc.name or exc} is not installed (pip install 'mt_gym[rl]')")
        return []
    folder = Path(resolve_agents_dir(config.agents_dir), config.agent)
    if not folder.is_dir():
        raise ValueError(f"agent: no agent folder {str(folder)!r}; give {{algo}}/{{env}}_{{seed}} "
                         f"of agents_dir, or --agent '' to show none")
    try:
        return [load_agent(folder)]
    except ImportError as exc:
        print(f"no agent row: {exc.name or exc} is not installed (pip install 'mt_gym[rl]')")
        return []


def pd_runs(error: float, horizon: float) -> dict[str, Trajectory]:
    """The tanh-PD (the paper's law, mt_gym's gains) from ``x̃1(0) = error`` at the 1 ms it needs
    and at the env's 10 ms."""
    pd = SwitchedTanhPD()
    runs: dict[str, Trajectory] = {}
    for dt in (pd.control_dt, 0.01):
        env = make_scoring_env(dt, horizon)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CoarseControlPeriodWarning)
            runs[f"PD at {dt * 1e3:g} ms"] = rollout(env, pd, options={"error": error})
        env.close()
    return runs


def _summary(name: str, traj: Trajectory) -> str:
    end = (f"terminated after {traj.times[-1]:.2f} s" if traj.terminated
           else f"final |x~1| {1e3 * abs(traj.states[-1, 0]):.3f} mm")
    return f"  {name:<12} {end}, settling (1 mm) {traj.settling_time():.2f} s"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym demo``."""
    start = time.perf_counter()
    config = parse_dataclass(DemoConfig, argv, prog="mt-gym demo", description=__doc__ or "")
    config.refuse_existing(OUTPUTS)
    out = Path(config.out_dir)
    runs = paper_case_runs(_load_agent(config), config.optimal_cache)
    print(f"The paper's case, x~1(0) = {PAPER_ERROR} m at rest, scored by the benchmark "
          "(BenchmarkCost over 3 s; success: |x~1| < 1 mm over the last 0.5 s):")
    print(paper_case_table(runs))
    status = {r.family: r.rows[0]["status"] for r in runs}.get("optimal")
    if status == "ok":
        print("J*: the best local optimum IPOPT found for this non-convex problem (read from "
              f"{config.optimal_cache}), not a proven global minimum.")
    elif status is not None:
        print(f"J*: not in {config.optimal_cache!r} (`mt-gym benchmark` solves and caches it)")
    long = pd_runs(PAPER_ERROR, config.horizon)
    print(f"The tanh-PD (paper's law, mt_gym's gains) over {config.horizon:g} s: stable at "
          "the 1 ms it needs, not at the "
          "env's 10 ms:")
    for name, traj in long.items():
        print(_summary(name, traj))
    out.mkdir(parents=True, exist_ok=True)
    try:
        from ..benchmark.report import plot_paper_case

        print(f"wrote {plot_paper_case(runs, out / 'paper_case.png')}")
        _plot_pd(long, out / "pd_rollout.png")
    except ImportError as exc:
        print(f"no figures: {exc.name or exc} is not installed (pip install 'mt_gym[analysis]')")
    if config.gif:
        _animate(runs, out / "paper_case.gif")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _animate(runs: list[ControllerRun], path: Path) -> None:
    from gymnasium.error import DependencyNotInstalled

    from ..benchmark.animation import animate_trajectories

    trajs = {r.name: t for r in runs if (t := r.trajectories.get("paper")) is not None}
    try:
        n = animate_trajectories(trajs, path)
    except (ImportError, DependencyNotInstalled) as exc:
        print(f"no animation: {exc} (pip install 'mt_gym[render]' pillow)")
        return
    print(f"wrote {path} ({n} frames, one per 25 ms of the episodes, played 4 times slower "
          "than real time)")


def _plot_pd(runs: dict[str, Trajectory], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for name, traj in runs.items():
        axes[0].plot(traj.times, 1e3 * traj.states[:, 0], label=name)
        axes[1].step(traj.times[:-1], traj.actions[:, 0], where="post", label=name)
        axes[2].step(traj.times[:-1], traj.actions[:, 1], where="post", label=name)
    axes[0].set_ylabel("error x~1 [mm]")
    axes[0].set_ylim(-60, 60)
    axes[1].set_ylabel("u1")
    axes[2].set_ylabel("u2")
    axes[2].set_xlabel("time [s]")
    axes[0].legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")
