"""A tiny real gymnasium env with the simulator interface, for exact executor/learner tests.

A point on a line: the action ``[push]`` is the velocity for one tick (position += push). The
episode finishes at ``position >= goal`` and leaves the "track" at ``position < -1``. Every
action applied is logged, so tests can see exactly which movement was held for how many ticks.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class Corridor(gym.Env):
    """Deterministic 1-D corridor with named features and the track-like ``info`` keys."""

    metadata = {"render_modes": []}
    movement_names = ("push",)
    feature_names = ("position", "velocity")
    tick_ms = 20

    def __init__(self, goal: float = 10.0, start: float = 0.0) -> None:
        self.goal = goal
        self.start = start
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.actions: list[float] = []
        self.resets = 0

    def _info(self) -> dict[str, Any]:
        return {
            "progress_m": self.position,
            "finished": self.position >= self.goal,
            "off_track": self.position < -1.0,
            "section_time_s": self.t * 0.02,
            "x": self.position,
            "y": 0.0,
            "lateral_m": 0.0,
            "speed_mps": abs(self.velocity),
        }

    def _obs(self) -> np.ndarray:
        return np.array([self.position, self.velocity], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.position, self.velocity, self.t = float(self.start), 0.0, 0
        self.resets += 1
        self.actions.append(np.nan)  # marks an episode boundary in the log
        return self._obs(), self._info()

    def step(self, action):
        push = float(np.asarray(action)[0])
        self.actions.append(push)
        self.velocity = push
        self.position += push
        self.t += 1
        info = self._info()
        terminated = bool(info["finished"] or info["off_track"])
        return self._obs(), 0.0, terminated, False, info


def corridor_library(macros: list[list[tuple[float, int]]]):
    """A MacroLibrary over the ``push`` movement: each macro a list of (push, duration_ms)."""
    from macrolab.generation.library import Macro, MacroLibrary

    return MacroLibrary(
        ("push",),
        [
            Macro(
                np.array([[p] for p, _ in macro], dtype=np.float32),
                np.array([d for _, d in macro], dtype=np.int32),
            )
            for macro in macros
        ],
    )
