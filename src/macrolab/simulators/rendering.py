"""Drawing the built-in simulator with pygame: a track map, the car and its trail.

The map (asphalt, edges, start line, section start and end) is drawn once onto a background
surface; each frame blits it and adds the trail and the car. ``rgb_array`` returns the frame as
an H x W x 3 uint8 array; ``human`` shows it in a window at the tick rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from macrolab.tracks import Track

ASPHALT = (70, 70, 76)
GRASS = (46, 110, 52)
EDGE = (235, 235, 235)
START_LINE = (250, 250, 250)
SECTION_MARK = (250, 200, 40)
TRAIL = (255, 120, 40)
CAR = (220, 30, 30)
TEXT = (255, 255, 255)

CAR_LENGTH_M = 4.4
CAR_WIDTH_M = 1.9


class TrackRenderer:
    """Renders one track at a fixed size; the car is drawn to scale (at least a few pixels)."""

    def __init__(
        self,
        track: Track,
        size_px: int = 600,
        *,
        section_marks_m: Sequence[float] = (),
        window_title: str = "macrolab track driving",
    ) -> None:
        import pygame

        self.pygame = pygame
        self.track = track
        self.size = int(size_px)
        self.window_title = window_title
        left, right = track.edges(step_m=2.0)
        points = np.vstack([left, right])
        low = points.min(axis=0)
        high = points.max(axis=0)
        margin = 0.06 * self.size
        self.scale = (self.size - 2 * margin) / float(max(high - low))
        centre = 0.5 * (low + high)
        self.offset = np.array([self.size / 2, self.size / 2]) - self.scale * centre * np.array(
            [1, -1]
        )
        self.background = pygame.Surface((self.size, self.size))
        self.background.fill(GRASS)
        screen_left = self.to_screen(left)
        screen_right = self.to_screen(right)
        for i in range(len(screen_left) - 1):
            quad = [screen_left[i], screen_left[i + 1], screen_right[i + 1], screen_right[i]]
            pygame.draw.polygon(self.background, ASPHALT, quad)
        pygame.draw.lines(self.background, EDGE, track.closed, screen_left, 1)
        pygame.draw.lines(self.background, EDGE, track.closed, screen_right, 1)
        self._mark(0.0, START_LINE, 3)
        for s in section_marks_m:
            self._mark(float(s), SECTION_MARK, 2)
        self.window = None
        self.clock = None
        self.font = None

    def to_screen(self, xy: np.ndarray) -> list[tuple[float, float]]:
        """World metres (y up) to screen pixels (y down)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        screen = self.offset + self.scale * xy * np.array([1.0, -1.0])
        return [(float(a), float(b)) for a, b in screen]

    def _mark(self, s: float, colour: tuple[int, int, int], width: int) -> None:
        half = self.track.half_width_m
        a = self.track.pose_at(s, half)[:2]
        b = self.track.pose_at(s, -half)[:2]
        self.pygame.draw.line(self.background, colour, *self.to_screen(np.array([a, b])), width)

    def draw(
        self, x: float, y: float, heading: float, trail: Sequence[tuple[float, float]], caption: str
    ) -> Any:
        """A frame as a pygame Surface."""
        pygame = self.pygame
        frame = self.background.copy()
        if len(trail) > 1:
            pygame.draw.lines(frame, TRAIL, False, self.to_screen(np.asarray(trail)), 2)
        length = max(CAR_LENGTH_M, 8.0 / self.scale)
        width = max(CAR_WIDTH_M, 4.0 / self.scale)
        c, s = math.cos(heading), math.sin(heading)
        corners = []
        for along, across in ((0.5, 0.5), (0.5, -0.5), (-0.5, -0.5), (-0.5, 0.5)):
            corners.append(
                (
                    x + along * length * c - across * width * s,
                    y + along * length * s + across * width * c,
                )
            )
        pygame.draw.polygon(frame, CAR, self.to_screen(np.array(corners)))
        if caption:
            if self.font is None:
                pygame.font.init()
                self.font = pygame.font.Font(None, max(14, self.size // 32))
            frame.blit(self.font.render(caption, True, TEXT), (8, 8))
        return frame

    def rgb_array(self, *args, **kwargs) -> np.ndarray:
        """A frame as uint8[H, W, 3]."""
        frame = self.draw(*args, **kwargs)
        width, height = frame.get_size()
        # one copy of the pixels in row order (surfarray gives columns first, then a transpose)
        pixels = self.pygame.image.tobytes(frame, "RGB")
        return np.frombuffer(pixels, np.uint8).reshape(height, width, 3).copy()

    def show(self, *args, fps: int = 50, **kwargs) -> None:
        """Show a frame in the window (opened on first use), at most ``fps`` frames a second."""
        pygame = self.pygame
        if self.window is None:
            pygame.display.init()
            pygame.display.set_caption(self.window_title)
            self.window = pygame.display.set_mode((self.size, self.size))
            self.clock = pygame.time.Clock()
        pygame.event.pump()
        self.window.blit(self.draw(*args, **kwargs), (0, 0))
        pygame.display.flip()
        self.clock.tick(fps)

    def close(self) -> None:
        """Close the window if one is open."""
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None
