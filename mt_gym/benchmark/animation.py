"""Several episodes animated side by side: one GIF, one panel per controller, drawn with the
env's renderer from the recorded states (so that the optimal reference, which is no env
rollout, is drawn like the others). Needs pygame (extra ``render``) and pillow."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..checks import require_positive
from ..evaluation import Trajectory
from ..outputs import atomic_path
from ..plant import PlantParams

__all__ = ["animate_trajectories"]


def _sample(traj: Trajectory, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The state at the sample nearest ``t`` and the excitation held there (the last ones
    after an episode that ended earlier)."""
    k = min(int(round(t / traj.control_dt)), len(traj.states) - 1)
    return traj.states[k], traj.actions[min(k, len(traj.actions) - 1)]


def animate_trajectories(trajectories: Mapping[str, Trajectory], path: str | Path,
                         params: PlantParams | None = None, frame_dt: float = 0.025,
                         slowdown: float = 4.0, hold: float = 1.5) -> int:
    """Write a GIF at ``path`` (atomically) with one panel per trajectory, stacked top to
    bottom in the mapping's order and labelled by its key and the time.

    Parameters
    ----------
    trajectories : mapping of str to Trajectory
        Label -> episode; they may have different control periods and lengths.
    path : str or Path
    params : PlantParams, optional
        The plant drawn (default: the nominal one).
    frame_dt : float
        Simulated time between frames [s].
    slowdown : float
        Playback slower than real time by this factor.
    hold : float
        Seconds the last frame stays before the GIF loops.

    Returns
    -------
    int
        The number of frames.

    Raises
    ------
    gymnasium.error.DependencyNotInstalled
        Without pygame.
    ImportError
        Without pillow.
    """
    from PIL import Image, ImageDraw

    from ..envs.rendering import Renderer

    for name, value in (("frame_dt", frame_dt), ("slowdown", slowdown)):
        require_positive(name, value)
    if not trajectories:
        raise ValueError("trajectories: nothing to animate; give at least one episode")
    renderer = Renderer(PlantParams() if params is None else params, "rgb_array", fps=30)
    end = max(float(traj.times[-1]) for traj in trajectories.values())
    frames = []
    try:
        for t in np.arange(0.0, end + 0.5 * frame_dt, frame_dt):
            panels = []
            for name, traj in trajectories.items():
                image = renderer.draw(*_sample(traj, t))
                assert image is not None  # an rgb_array renderer returns its frame
                panel = Image.fromarray(image)
                ImageDraw.Draw(panel).text((8, panel.height - 22), f"{name}    t = {t:.2f} s",
                                           fill=(0, 0, 0))
                panels.append(panel)
            frame = Image.new("RGB", (panels[0].width, sum(p.height for p in panels)))
            for k, panel in enumerate(panels):
                frame.paste(panel, (0, k * panel.height))
            # A 64-colour octree palette per frame: pillow's default (median cut) costs
            # ten times as long, for a drawing of a few flat colours and some text.
            frames.append(frame.quantize(colors=64, method=Image.Quantize.FASTOCTREE,
                                         dither=Image.Dither.NONE))
    finally:
        renderer.close()
    step_ms = int(round(1e3 * frame_dt * slowdown))
    durations = [step_ms] * (len(frames) - 1) + [max(step_ms, int(round(1e3 * hold)))]
    atomic_path(path, lambda tmp: frames[0].save(tmp, format="GIF", save_all=True,
                                                 append_images=frames[1:], duration=durations,
                                                 loop=0))
    return len(frames)
