"""Drawing of the mass between its two actuators with pygame, imported lazily."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled
from numpy.typing import NDArray

from ..plant import PlantParams

__all__: list[str] = ["MARGIN", "Renderer", "TARGET_COLOUR", "WIDTH"]

#: Frame size [px].
WIDTH, HEIGHT = 600, 200
#: Space [px] between the frame's edges and the walls.
MARGIN = 30
TRACK_Y = 110
MASS_SIZE = 36
WHITE, BLACK, GREY = (255, 255, 255), (0, 0, 0), (160, 160, 160)
#: RGB of the target's dashed line and of the error bar.
TARGET_COLOUR, ERROR_COLOUR = (40, 120, 40), (200, 40, 40)


def activation_colour(a: float) -> tuple[int, int, int]:
    """Pale grey at rest to saturated red at full activation."""
    a = float(np.clip(a, 0.0, 1.0))
    return (int(200 + 55 * a), int(200 * (1 - a)), int(200 * (1 - a)))


class Renderer:
    """Renders ``state`` as an RGB array or in a window; one per env (or sub-env)."""

    def __init__(self, params: PlantParams, render_mode: str, fps: int) -> None:
        try:
            import pygame
        except ImportError as e:
            raise DependencyNotInstalled(
                'pygame is not installed, run `pip install "mt_gym[render]"`'
            ) from e
        self._pygame = pygame
        self.params = params
        assert params.length is not None and params.target is not None  # PlantParams sets them
        self._length, self._target = params.length, params.target
        self.render_mode = render_mode
        self.fps = fps
        self.window: Any = None
        self.clock: Any = None
        self.font: Any = None

    def _to_px(self, position: float) -> int:
        span = WIDTH - 2 * MARGIN
        return int(round(MARGIN + span * position / self._length))

    def draw(self, state: NDArray[np.float64], action: NDArray[np.float64],
             target_offset: float = 0.0) -> NDArray[np.uint8] | None:
        """One frame; ``target_offset`` is ``r(t)`` [m] of a moving target (tracking)."""
        pg = self._pygame
        if self.font is None:
            pg.font.init()
            self.font = pg.font.Font(None, 20)
        surf = pg.Surface((WIDTH, HEIGHT))
        surf.fill(WHITE)
        p = self.params
        target_position = self._target + target_offset
        x1 = target_position - float(state[0])
        left, right, mass = self._to_px(0.0), self._to_px(self._length), self._to_px(x1)
        for wall in (left, right):
            pg.draw.rect(surf, BLACK, (wall - 4, TRACK_Y - 40, 4 if wall == left else 4, 80))
        half = MASS_SIZE // 2
        self._actuator(surf, left, mass - half, p.muscle1.tendon_slack_length, state[4])
        self._actuator(surf, right, mass + half, p.muscle2.tendon_slack_length, state[5])
        target = self._to_px(target_position)
        for y in range(TRACK_Y - 50, TRACK_Y + 50, 8):
            pg.draw.line(surf, TARGET_COLOUR, (target, y), (target, y + 4), 2)
        pg.draw.line(surf, ERROR_COLOUR, (mass, TRACK_Y + 30), (target, TRACK_Y + 30), 3)
        pg.draw.rect(surf, (60, 60, 140), (mass - half, TRACK_Y - half, MASS_SIZE, MASS_SIZE))
        text = (
            f"error {1e3 * state[0]:+7.2f} mm   u1 {action[0]:.3f}  u2 {action[1]:.3f}   "
            f"a1 {state[4]:.3f}  a2 {state[5]:.3f}"
        )
        surf.blit(self.font.render(text, True, BLACK), (MARGIN, 12))
        if self.render_mode == "human":
            if self.window is None:
                pg.display.init()
                self.window = pg.display.set_mode((WIDTH, HEIGHT))
                self.clock = pg.time.Clock()
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2))

    def _actuator(self, surf: Any, origin: int, end: int, tendon_length: float, a: float) -> None:
        """Tendon as a thin line from the wall, muscle belly as a thick bar coloured by ``a``."""
        pg = self._pygame
        direction = 1 if end > origin else -1
        tendon_px = int(round((WIDTH - 2 * MARGIN) * tendon_length / self._length))
        belly_start = origin + direction * tendon_px
        pg.draw.line(surf, GREY, (origin, TRACK_Y), (belly_start, TRACK_Y), 3)
        x0, x1 = sorted((belly_start, end))
        pg.draw.rect(surf, activation_colour(a), (x0, TRACK_Y - 12, max(x1 - x0, 1), 24))
        pg.draw.rect(surf, BLACK, (x0, TRACK_Y - 12, max(x1 - x0, 1), 24), 1)

    def close(self) -> None:
        if self.window is not None:
            self._pygame.display.quit()
            self.window = None
