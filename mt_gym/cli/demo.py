"""``mt-gym demo``: the paper's switched tanh-PD in the env, at a stable and at the default
control period; prints metrics, writes a plot and a GIF."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym

from ..benchmark.episodes import make_scoring_env
from ..controllers import CoarseControlPeriodWarning, SwitchedTanhPD
from ..evaluation import Trajectory, rollout
from ..files import RESULTS_ROOT, atomic_path, save_figure
from .args import parse_dataclass

__all__ = ["main"]


@dataclass
class DemoConfig:
    """The flags of ``mt-gym demo``."""

    out: str = f"{RESULTS_ROOT}/demo"
    """output folder"""
    error: float = 0.05
    """initial error [m]"""
    horizon: float = 30.0
    """episode length [s]"""
    no_gif: bool = False
    """skip the GIF"""


def _summary(name: str, traj: Trajectory) -> str:
    end = "terminated" if traj.terminated else "ran to the horizon"
    return (
        f"{name:<28} {end:<18} final |error| {1e3 * abs(traj.states[-1, 0]):8.3f} mm   "
        f"settling(1 mm) {traj.settling_time():7.2f} s   ISE(0-3 s) {traj.ise(3.0):.3e} m^2 s   "
        f"max u1 {traj.actions[:, 0].max():.4f}  max u2 {traj.actions[:, 1].max():.4f}"
    )


def pd_runs(error: float, horizon: float) -> dict[str, Trajectory]:
    """The paper's PD from ``x̃1(0) = error`` at the 1 ms it needs and at the env's 10 ms."""
    pd = SwitchedTanhPD()
    runs: dict[str, Trajectory] = {}
    for dt in (pd.control_dt, 0.01):
        env = make_scoring_env(dt, horizon)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CoarseControlPeriodWarning)
            runs[f"PD at {dt * 1e3:g} ms"] = rollout(env, pd, options={"error": error})
        env.close()
    return runs


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym demo``."""
    config = parse_dataclass(DemoConfig, argv, prog="mt-gym demo",
                             description=__doc__ or "")
    pd = SwitchedTanhPD()
    runs = pd_runs(config.error, config.horizon)
    print(f"Switched tanh-PD (kp={pd.kp}, kv={pd.kv}, mu1={pd.mu1}, mu2={pd.mu2}), "
          f"x~1(0) = {config.error} m")
    for name, traj in runs.items():
        print(_summary(name, traj))
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    _plot(runs, out / "pd_rollout.png")
    if not config.no_gif:
        _gif(pd, config.error, out / "pd_rollout.gif")
    return 0


def _plot(runs: dict[str, Trajectory], path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed (pip install 'mt_gym[analysis]'): no plot")
        return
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


def _gif(pd: SwitchedTanhPD, error: float, path: Path, seconds: float = 10.0) -> None:
    try:
        from PIL import Image

        env = gym.make(
            "AgonistAntagonist-v0", control_dt=pd.control_dt, horizon=seconds,
            max_episode_steps=round(seconds / pd.control_dt), render_mode="rgb_array",
        )
    except ImportError:
        print("pillow not installed: no GIF")
        return
    obs, _ = env.reset(options={"error": error})
    frames, every = [], round(0.1 / pd.control_dt)
    try:
        for k in range(round(seconds / pd.control_dt)):
            if k % every == 0:
                frames.append(Image.fromarray(env.render()))
            obs, *_ = env.step(pd.predict(obs)[0])
    except gym.error.DependencyNotInstalled as e:
        print(f"{e}: no GIF")
        return
    finally:
        env.close()
    atomic_path(path, lambda tmp: frames[0].save(tmp, format="GIF", save_all=True,
                                                 append_images=frames[1:], duration=100, loop=0))
    print(f"wrote {path} ({len(frames)} frames, one frame per 0.1 s, real time)")
