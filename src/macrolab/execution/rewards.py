"""Reward Collector (registry ``reward``): the per-tick reward the executor sums over a macro.

A reward is an object with ``reset(observation, info)`` at the start of an episode and
``__call__(observation, action, info, terminated, truncated) -> float`` after every tick. The
executor sums (discounts) the ticks of one macro into the macro's reward.

The default, ``section_time``, says what the paper's experiment wants, *finish the section as
fast as possible without leaving the track*::

    r_t = - time_cost_per_s * dt                  every tick (dt = 0.02 s)
          + progress_per_m * (progress_t - progress_{t-1})
          - off_track_penalty                     on the tick the car leaves the track
          + finish_bonus                          on the tick the car crosses the section end
          - unfinished_per_m * (L - progress_t)   on the last tick of an unfinished episode
          - timeout_penalty                       on the last tick of an episode out of time

with defaults 1 /s, 0.1 /m, 150, 0, 0, 0. Why this shape:

- Every run that finishes gets ``progress_per_m * L - time_cost_per_s * T + finish_bonus`` for
  section length ``L`` and time ``T``: the return ranks finished runs exactly by section time.
- The progress term is potential-based shaping (``Phi = progress_per_m * progress``); for the
  undiscounted return it telescopes, so it changes no preference between finished runs, but it
  tells an episode that left the track early from one that left it late, which is what lets
  learning start when almost nothing finishes yet.
- ``time_cost_per_s / progress_per_m`` is a speed (10 m/s by default): each tick pays the metres
  gained on a "ghost car" at that speed. Below the speeds a macro set actually drives, surviving
  pays and Q = 0 is pessimistic, so Monte Carlo keeps what worked; above them, surviving costs
  reward and Q = 0 becomes optimistic everywhere (exhaustive exploration of 40 macros per
  state). Measured on E-Track 5 0..390 m (standing start, 8,000 MC episodes, 3 seeds each):
  with a 10 m/s ghost both the human-defined library (16.9 s) and a demonstration library
  (k-medoids: 16.2-17.8 s) finished every one of six seeds; with a 20 m/s ghost
  (``time_cost_per_s: 2``) the demonstration library got faster (14.9-16.1 s over six seeds)
  but the human-defined one never finished. The default is the one that works for every
  library tried; the stronger time signal is one override away.
- With ``off_track_penalty > time_cost_per_s * max_episode_s`` every finished run, however
  slow, has a higher return than every run that leaves the track (a crash collects at most
  ``progress_per_m * L - off_track_penalty``): leaving the track is never a shortcut. The
  training stage checks this and warns when the config breaks it.

``progress`` is the same formula with no time cost: speed is rewarded only through progress per
tick (a common racing reward); ``time_only`` has no shaping: minus the elapsed time and the
penalty (add ``unfinished_per_m`` so that a crash late is better than a crash early).

Simulators report ``progress_m`` (metres from the section start) and, where they have it,
``distance_m`` (cumulative across laps, never wrapping); ``off_track`` and ``finished`` flags.
``unfinished_per_m`` needs the section length, passed by training from the simulator's
``section_length_m``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from macrolab.errors import ConfigError
from macrolab.registry import register
from macrolab.units import TICK_S


class SectionTimeReward:
    """Time cost per tick, progress term, off-track penalty, finish bonus (see module doc)."""

    def __init__(
        self,
        *,
        time_cost_per_s: float,
        progress_per_m: float,
        off_track_penalty: float,
        finish_bonus: float,
        unfinished_per_m: float = 0.0,
        section_length_m: float | None = None,
        tick_s: float = TICK_S,
        timeout_penalty: float = 0.0,
    ) -> None:
        for key, value in (
            ("time_cost_per_s", time_cost_per_s),
            ("progress_per_m", progress_per_m),
            ("off_track_penalty", off_track_penalty),
            ("unfinished_per_m", unfinished_per_m),
            ("timeout_penalty", timeout_penalty),
        ):
            if not value >= 0:
                raise ConfigError(f"reward.{key} must be >= 0, got {value!r}")
        self.time_cost_per_s = float(time_cost_per_s)
        self.progress_per_m = float(progress_per_m)
        self.off_track_penalty = float(off_track_penalty)
        self.finish_bonus = float(finish_bonus)
        self.unfinished_per_m = float(unfinished_per_m)
        self.timeout_penalty = float(timeout_penalty)
        if self.unfinished_per_m > 0 and section_length_m is None:
            raise ConfigError(
                "reward.unfinished_per_m needs a simulator with a section length (section_length_m)"
            )
        self.section_length_m = float(section_length_m or 0.0)
        self.tick_s = float(tick_s)
        self._last_distance = 0.0
        self._was_off_track = False

    def reset(self, observation: np.ndarray, info: Mapping[str, Any]) -> None:
        self._last_distance = _distance(info)
        self._was_off_track = bool(info.get("off_track", False))

    def __call__(
        self,
        observation: np.ndarray,
        action: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> float:
        distance = _distance(info)
        reward = -self.time_cost_per_s * self.tick_s + self.progress_per_m * (
            distance - self._last_distance
        )
        self._last_distance = distance
        off_track = bool(info.get("off_track", False))
        if off_track and not self._was_off_track:
            reward -= self.off_track_penalty
        self._was_off_track = off_track
        if info.get("finished", False):
            reward += self.finish_bonus
        elif (terminated or truncated) and self.unfinished_per_m > 0:
            reward -= self.unfinished_per_m * (self.section_length_m - distance)
        if truncated and not terminated and not off_track:  # out of time
            reward -= self.timeout_penalty
        return reward

    def compiled_parameters(self) -> np.ndarray:
        """float64[6]: time cost per tick, progress per m, off-track penalty, finish bonus,
        penalty per metre short of the finish at an unfinished end, penalty for running out
        of time.

        The compiled path evaluates the same formula in the same order from these numbers.
        """
        return np.array(
            [
                self.time_cost_per_s * self.tick_s,
                self.progress_per_m,
                self.off_track_penalty,
                self.finish_bonus,
                self.unfinished_per_m,
                self.timeout_penalty,
            ],
            dtype=np.float64,
        )


def _distance(info: Mapping[str, Any]) -> float:
    if "distance_m" in info:
        return float(info["distance_m"])
    return float(info["progress_m"])


@register("reward", "section_time")
def section_time(
    time_cost_per_s: float = 1.0,
    progress_per_m: float = 0.1,
    off_track_penalty: float = 150.0,
    finish_bonus: float = 0.0,
    unfinished_per_m: float = 0.0,
    section_length_m: float | None = None,
) -> SectionTimeReward:
    """Finish the section fast without leaving the track: time cost, progress, off-track penalty."""
    return SectionTimeReward(
        time_cost_per_s=time_cost_per_s,
        progress_per_m=progress_per_m,
        off_track_penalty=off_track_penalty,
        finish_bonus=finish_bonus,
        unfinished_per_m=unfinished_per_m,
        section_length_m=section_length_m,
    )


@register("reward", "progress")
def progress(
    progress_per_m: float = 0.1,
    off_track_penalty: float = 100.0,
    finish_bonus: float = 0.0,
    timeout_penalty: float = 0.0,
) -> SectionTimeReward:
    """Progress along the track per tick (speed), minus a penalty for leaving the track and
    one for running out of time (so that standing still until the time limit is no refuge)."""
    return SectionTimeReward(
        time_cost_per_s=0.0,
        progress_per_m=progress_per_m,
        off_track_penalty=off_track_penalty,
        finish_bonus=finish_bonus,
        timeout_penalty=timeout_penalty,
    )


@register("reward", "time_only")
def time_only(
    time_cost_per_s: float = 1.0,
    off_track_penalty: float = 100.0,
    finish_bonus: float = 0.0,
    unfinished_per_m: float = 0.0,
    section_length_m: float | None = None,
) -> SectionTimeReward:
    """Minus the elapsed time per tick and a penalty for leaving the track; no shaping."""
    return SectionTimeReward(
        time_cost_per_s=time_cost_per_s,
        progress_per_m=0.0,
        off_track_penalty=off_track_penalty,
        finish_bonus=finish_bonus,
        unfinished_per_m=unfinished_per_m,
        section_length_m=section_length_m,
    )
