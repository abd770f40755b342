"""``macrolab/TrackDriving-v0``: a TORCS-style car on a TORCS track, one 20 ms tick per step.

The physics is the compiled step of :mod:`macrolab.simulators.track_driving.compiled`; this Env
wraps it in the gymnasium API, adds the configured noise with its seeded generator, keeps the
lap and section clocks for ``info`` and renders.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from macrolab.errors import ConfigError
from macrolab.simulators import common
from macrolab.simulators.track_driving import compiled
from macrolab.simulators.track_driving.car import CarParameters, top_speed_mps
from macrolab.tracks import Track, load_track
from macrolab.units import DRIVING_MOVEMENTS, TICK_MS

RENDER_FPS = 1000 // TICK_MS
TRAIL_POINTS = 5000
MAX_YAW_RATE = 50.0  # rad/s: observation bound, far beyond any spin


class TrackDrivingEnv(gym.Env):
    """A bicycle-model car on a track: action ``[steer, accel, brake]`` held for one tick.

    Observation: a flat float32 Box of named track-relative features (:attr:`feature_names`,
    see :func:`~macrolab.simulators.track_driving.compiled.feature_names`). Reward: metres
    gained along the track in the tick. An episode ends when the section is driven
    (``terminated``, ``info["finished"]``), when the car leaves the track if
    ``terminate_off_track`` (``terminated``, ``info["off_track"]``), or after ``max_time_s``
    (``truncated``).

    Args:
        track: a built-in track name (``conf/tracks/<name>.yaml``), a path to a track YAML or
            TORCS XML file, or a :class:`~macrolab.tracks.Track`.
        section: a named section of the track (its ``sections:``); overrides start_m / end_m.
        start_m: where the episode starts, metres along the track from the start line.
        end_m: where it ends; ``None`` drives ``laps`` whole laps from ``start_m``. On a closed
            track an ``end_m`` below ``start_m`` runs through the start line.
        laps: whole laps to drive when ``end_m`` is ``None``.
        start_speed_mps: speed at the start, on the centreline, aligned with the track.
        start_lateral_m: lateral offset at the start (positive left).
        off_track_margin_m: how far beyond the edge the car's centre may go before it counts
            as off the track.
        terminate_off_track: end the episode on leaving the track (else drive on, on grass).
        max_time_s: truncate after this long; ``None``: 30 s + 1 s per 5 m of section.
        lookahead_m: distances ahead for the ``curvature_ahead_<d>m_1pm`` features.
        action_noise_std: Gaussian noise added to each movement every tick, by name
            (``{steer: 0.02}``), then clipped to the action range.
        observation_noise_std: Gaussian noise added to features, by feature name.
        start_noise_std: Gaussian noise on the start: ``lateral_m``, ``speed_mps``,
            ``heading_rad``.
        car: car parameters (:class:`~macrolab.simulators.track_driving.car.CarParameters`).
        render_mode: ``"rgb_array"`` or ``"human"``.
        render_size_px: side of the square rendering.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": RENDER_FPS}
    movement_names: tuple[str, ...] = DRIVING_MOVEMENTS
    tick_ms: int = TICK_MS

    def __init__(
        self,
        track: str | Track = "e_track_5",
        section: str | None = None,
        start_m: float = 0.0,
        end_m: float | None = None,
        laps: int = 1,
        start_speed_mps: float = 0.0,
        start_lateral_m: float = 0.0,
        off_track_margin_m: float = 0.0,
        terminate_off_track: bool = True,
        max_time_s: float | None = None,
        lookahead_m: Sequence[float] = compiled.DEFAULT_LOOKAHEAD_M,
        action_noise_std: Mapping[str, float] | None = None,
        observation_noise_std: Mapping[str, float] | None = None,
        start_noise_std: Mapping[str, float] | None = None,
        car: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        render_size_px: int = 600,
    ) -> None:
        common.check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.track: Track = track if isinstance(track, Track) else load_track(track)
        self.car = CarParameters.from_config(dict(car) if car is not None else None)

        self.start_m, self.end_m, self.section_length_m = common.track_section(
            self.track, section, start_m, end_m, laps
        )
        self.laps = int(laps)
        self.max_time_s = common.resolve_max_time_s(max_time_s, self.section_length_m)
        lookahead = common.check_lookahead(lookahead_m)
        if not start_speed_mps >= 0:
            raise ConfigError(f"simulator.start_speed_mps must be >= 0, got {start_speed_mps!r}")
        self.start_speed_mps = float(start_speed_mps)
        self.start_lateral_m = float(start_lateral_m)
        self.terminate_off_track = bool(terminate_off_track)
        self.off_track_margin_m = float(off_track_margin_m)

        self.feature_names: tuple[str, ...] = compiled.feature_names(lookahead)
        self.action_noise = common.noise_vector(
            "simulator.action_noise_std", action_noise_std, self.movement_names
        )
        self.observation_noise = common.noise_vector(
            "simulator.observation_noise_std", observation_noise_std, self.feature_names
        )
        self.start_noise = common.noise_vector(
            "simulator.start_noise_std", start_noise_std, common.START_NOISE_NAMES
        )

        self._segments, self._info = self.track.arrays()
        self._car = self.car.to_array()
        self.course = compiled.make_course(
            self.track,
            start_m=self.start_m,
            section_length_m=self.section_length_m,
            off_track_margin_m=self.off_track_margin_m,
            terminate_off_track=self.terminate_off_track,
            max_time_s=self.max_time_s,
            lookahead_m=lookahead,
        )
        self.state = compiled.new_state()
        self._features = np.zeros(len(self.feature_names))

        self.action_space = common.movement_space()
        low, high = self._feature_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        self.render_size_px = int(render_size_px)
        self._renderer = None
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._lap_times: list[float] = []
        self._reset_state(0.0, 0.0, 0.0)

    def _feature_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Finite bounds no episode can leave: how far and fast the car can go in max_time_s."""
        top = 1.5 * top_speed_mps(self.car)
        reach = top * self.max_time_s + abs(self.start_lateral_m) + self.section_length_m
        return common.feature_bounds(
            self.feature_names,
            max_curvature_1pm=common.curvature_bound(self.track.min_radius_m),
            wheel_lock_rad=self.car.steer_lock_rad,
            bounds={
                "progress_m": (-reach, reach),
                "progress_frac": (-reach / self.section_length_m, reach / self.section_length_m),
                "lateral_m": (-reach, reach),
                "lateral_frac": (-reach / self.track.half_width_m, reach / self.track.half_width_m),
                "speed_mps": (0.0, top),
                "lateral_speed_mps": (-top, top),
                "yaw_rate_radps": (-MAX_YAW_RATE, MAX_YAW_RATE),
            },
        )

    # -- gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the car at the section start (plus the configured start noise)."""
        super().reset(seed=seed)
        self._reset_state(*common.draw_start_noise(self.start_noise, self.np_random))
        observation = self._observe()
        info = self._info_dict()
        if self.render_mode == "human":
            self.render()
        return observation, info

    def _reset_state(self, lateral_noise: float, speed_noise: float, heading_noise: float) -> None:
        compiled.reset(
            self.state,
            self._segments,
            self._info,
            self.course,
            self.start_lateral_m + lateral_noise,
            max(self.start_speed_mps + speed_noise, 0.0),
            heading_noise,
        )
        self._lap_times = []
        self._trail.clear()
        self._trail.append((self.state[compiled.S_X], self.state[compiled.S_Y]))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``[steer, accel, brake]`` for one 20 ms tick."""
        steer, accel, brake = common.held_movement(
            action, self.action_noise, self.np_random, self.action_space
        )
        state = self.state
        before = state[compiled.S_PROGRESS]
        laps_before = state[compiled.S_LAPS_DONE]
        status = compiled.step_tick(
            state,
            steer,
            accel,
            brake,
            self._segments,
            self._info,
            self._car,
            self.course,
        )
        if state[compiled.S_LAPS_DONE] > laps_before:
            self._lap_times.append(float(state[compiled.S_LAST_LAP_TIME]))
        if self.render_mode is not None:
            self._trail.append((state[compiled.S_X], state[compiled.S_Y]))
        reward = float(state[compiled.S_PROGRESS] - before)
        terminated, truncated = common.terminated_truncated(status)
        observation = self._observe()
        info = self._info_dict()
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: uint8[H, W, 3] track map with the car and its trail; ``human``: window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            from macrolab.simulators.track_driving.rendering import TrackRenderer

            marks = common.section_marks_m(self.start_m, self.end_m)
            self._renderer = TrackRenderer(self.track, self.render_size_px, section_marks_m=marks)
        state = self.state
        caption = (
            f"{self.track.name}  t={state[compiled.S_TIME]:6.2f} s  "
            f"v={compiled.speed_of(state) * 3.6:5.1f} km/h  "
            f"{state[compiled.S_PROGRESS]:7.1f}/{self.section_length_m:.0f} m"
        )
        args = (state[compiled.S_X], state[compiled.S_Y], state[compiled.S_HEADING], self._trail)
        if self.render_mode == "rgb_array":
            return self._renderer.rgb_array(*args, caption=caption)
        self._renderer.show(*args, caption=caption, fps=self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- internals -----------------------------------------------------------------------

    def _observe(self) -> np.ndarray:
        compiled.observe(self.state, self._segments, self._info, self.course, self._features)
        features = common.noisy_observation(
            self._features, self.observation_noise, self.np_random, self.observation_space
        )
        return np.clip(features, self.observation_space.low, self.observation_space.high)

    def _info_dict(self) -> dict[str, Any]:
        state = self.state
        return common.driving_info(
            progress_m=float(state[compiled.S_PROGRESS]),
            track_position_m=float(state[compiled.S_TRACK_S]),
            status=int(state[compiled.S_STATUS]),
            off_track=bool(state[compiled.S_IS_OFF_TRACK] > 0.5),
            off_track_events=int(state[compiled.S_OFF_TRACK_EVENTS]),
            section_time_s=float(state[compiled.S_FINISH_TIME]),
            lap_times_s=self._lap_times,
            time_s=float(state[compiled.S_TIME]),
            x=float(state[compiled.S_X]),
            y=float(state[compiled.S_Y]),
            heading_rad=float(math.remainder(state[compiled.S_HEADING], 2 * math.pi)),
            lateral_m=float(state[compiled.S_LATERAL]),
            speed_mps=float(compiled.speed_of(state)),
        )

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(segments, info, car, course)``: this Env's configuration for the compiled path."""
        return self._segments, self._info, self._car, self.course
