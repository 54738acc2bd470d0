"""``mt-gym demo``: the paper's switched tanh-PD in the env, at a stable and at the default
control period; prints metrics, writes a plot and a GIF."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import gymnasium as gym

from .controllers import CoarseControlPeriodWarning, SwitchedTanhPD
from .evaluation import Trajectory, rollout


def _summary(name: str, traj: Trajectory) -> str:
    end = "terminated" if traj.terminated else "ran to the horizon"
    return (
        f"{name:<28} {end:<18} final |error| {1e3 * abs(traj.states[-1, 0]):8.3f} mm   "
        f"settling(1 mm) {traj.settling_time():7.2f} s   ISE(0-3 s) {traj.ise(3.0):.3e} m^2 s   "
        f"max u1 {traj.actions[:, 0].max():.4f}  max u2 {traj.actions[:, 1].max():.4f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mt-gym demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/demo"), help="output folder")
    parser.add_argument("--error", type=float, default=0.05, help="initial error [m]")
    parser.add_argument("--horizon", type=float, default=30.0, help="episode length [s]")
    parser.add_argument("--no-gif", action="store_true", help="skip the GIF")
    args = parser.parse_args(argv)

    pd = SwitchedTanhPD()
    runs: dict[str, Trajectory] = {}
    for dt in (pd.control_dt, 0.01):
        env = gym.make(
            "AgonistAntagonist-v0",
            control_dt=dt,
            horizon=args.horizon,
            max_episode_steps=round(args.horizon / dt),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CoarseControlPeriodWarning)
            runs[f"PD at {dt * 1e3:g} ms"] = rollout(env, pd, options={"error": args.error})
        env.close()
    print(f"Switched tanh-PD (kp={pd.kp}, kv={pd.kv}, mu1={pd.mu1}, mu2={pd.mu2}), "
          f"x~1(0) = {args.error} m")
    for name, traj in runs.items():
        print(_summary(name, traj))

    args.out.mkdir(parents=True, exist_ok=True)
    _plot(runs, args.out / "pd_rollout.png")
    if not args.no_gif:
        _gif(pd, args.error, args.out / "pd_rollout.gif")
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
    fig.savefig(path, dpi=100)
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
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=100, loop=0)
    print(f"wrote {path} ({len(frames)} frames, one frame per 0.1 s, real time)")


if __name__ == "__main__":
    raise SystemExit(main())
