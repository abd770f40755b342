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

from macrolab.errors import ConfigError, MacrolabError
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
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"simulator.render_mode must be one of {self.metadata['render_modes']} or null, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.track: Track = track if isinstance(track, Track) else load_track(track)
        self.car = CarParameters.from_config(dict(car) if car is not None else None)

        if section is not None:
            named = self.track.section(str(section))
            start_m, end_m = named.start_m, named.end_m
        if end_m is None:
            if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
                raise ConfigError(f"simulator.laps must be a whole number >= 1, got {laps!r}")
            if not self.track.closed:
                raise ConfigError(
                    f"simulator.end_m: track {self.track.name!r} is open, so it has no laps; "
                    "give end_m"
                )
            self.track.check_section(float(start_m), float(start_m), where="simulator")
            section_length = laps * self.track.length_m
        else:
            section_length = self.track.check_section(
                float(start_m), float(end_m), where="simulator"
            )
        self.start_m = float(start_m)
        self.end_m = None if end_m is None else float(end_m)
        self.laps = int(laps)
        self.section_length_m = float(section_length)
        if max_time_s is None:
            max_time_s = 30.0 + self.section_length_m / 5.0
        if not max_time_s > 0:
            raise ConfigError(f"simulator.max_time_s must be > 0, got {max_time_s!r}")
        self.max_time_s = float(max_time_s)
        lookahead = tuple(float(d) for d in lookahead_m)
        if any(not d > 0 for d in lookahead) or list(lookahead) != sorted(lookahead):
            raise ConfigError(
                f"simulator.lookahead_m must be increasing distances > 0, got {list(lookahead)}"
            )
        if not start_speed_mps >= 0:
            raise ConfigError(f"simulator.start_speed_mps must be >= 0, got {start_speed_mps!r}")
        self.start_speed_mps = float(start_speed_mps)
        self.start_lateral_m = float(start_lateral_m)
        self.terminate_off_track = bool(terminate_off_track)
        self.off_track_margin_m = float(off_track_margin_m)

        self.feature_names: tuple[str, ...] = compiled.feature_names(lookahead)
        self.action_noise = _noise_vector(
            "simulator.action_noise_std", action_noise_std, self.movement_names
        )
        self.observation_noise = _noise_vector(
            "simulator.observation_noise_std", observation_noise_std, self.feature_names
        )
        start_noise = _noise_vector(
            "simulator.start_noise_std", start_noise_std, ("lateral_m", "speed_mps", "heading_rad")
        )
        self.start_noise = start_noise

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

        self.action_space = spaces.Box(
            np.array([-1.0, 0.0, 0.0], np.float32),
            np.array([1.0, 1.0, 1.0], np.float32),
            dtype=np.float32,
        )
        low, high = self._feature_bounds(lookahead)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        self.render_size_px = int(render_size_px)
        self._renderer = None
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._lap_times: list[float] = []
        self._reset_state(0.0, 0.0, 0.0)

    def _feature_bounds(self, lookahead: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Finite bounds no episode can leave: how far and fast the car can go in max_time_s."""
        top = 1.5 * top_speed_mps(self.car)
        reach = top * self.max_time_s + abs(self.start_lateral_m) + self.section_length_m
        k = 1.0 / self.track.min_radius_m if math.isfinite(self.track.min_radius_m) else 0.0
        k = k * (1 + 1e-6)
        angle = math.pi * (1 + 1e-6)
        lock = self.car.steer_lock_rad * (1 + 1e-6)
        bounds = {
            "progress_m": (-reach, reach),
            "progress_frac": (-reach / self.section_length_m, reach / self.section_length_m),
            "lateral_m": (-reach, reach),
            "lateral_frac": (-reach / self.track.half_width_m, reach / self.track.half_width_m),
            "heading_error_rad": (-angle, angle),
            "speed_mps": (0.0, top),
            "lateral_speed_mps": (-top, top),
            "yaw_rate_radps": (-MAX_YAW_RATE, MAX_YAW_RATE),
            "wheel_angle_rad": (-lock, lock),
            "curvature_1pm": (-k, k),
        }
        low = np.empty(len(self.feature_names), np.float32)
        high = np.empty(len(self.feature_names), np.float32)
        for i, name in enumerate(self.feature_names):
            low[i], high[i] = bounds.get(name, (-k, k))  # the rest: curvature ahead
        return low, high

    # -- gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the car at the section start (plus the configured start noise)."""
        super().reset(seed=seed)
        lateral = speed = heading = 0.0
        if self.start_noise is not None:
            lateral, speed, heading = self.np_random.normal(0.0, self.start_noise)
        self._reset_state(lateral, speed, heading)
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
        movement = np.asarray(action, dtype=np.float64).reshape(-1)
        if movement.shape != (3,) or not np.all(np.isfinite(movement)):
            raise MacrolabError(
                f"action must be 3 finite numbers [steer, accel, brake], got {action!r}"
            )
        if self.action_noise is not None:
            movement = movement + self.np_random.normal(0.0, self.action_noise)
        steer, accel, brake = np.clip(movement, self.action_space.low, self.action_space.high)
        state = self.state
        before = state[compiled.S_PROGRESS]
        laps_before = state[compiled.S_LAPS_DONE]
        status = compiled.step_tick(
            state,
            float(steer),
            float(accel),
            float(brake),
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
        terminated = status in (compiled.FINISHED, compiled.OFF_TRACK)
        truncated = status == compiled.TIMEOUT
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

            marks = [] if self.end_m is None and self.start_m == 0.0 else [self.start_m]
            if self.end_m is not None:
                marks.append(self.end_m)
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
        features = self._features
        if self.observation_noise is not None:
            features = features + self.np_random.normal(0.0, self.observation_noise)
        features = features.astype(np.float32)
        return np.clip(features, self.observation_space.low, self.observation_space.high)

    def _info_dict(self) -> dict[str, Any]:
        state = self.state
        status = int(state[compiled.S_STATUS])
        finished = status == compiled.FINISHED
        heading = float(math.remainder(state[compiled.S_HEADING], 2 * math.pi))
        return {
            "progress_m": float(state[compiled.S_PROGRESS]),
            "track_position_m": float(state[compiled.S_TRACK_S]),
            "finished": finished,
            "off_track": bool(state[compiled.S_IS_OFF_TRACK] > 0.5),
            "off_track_events": int(state[compiled.S_OFF_TRACK_EVENTS]),
            "section_time_s": float(state[compiled.S_FINISH_TIME]) if finished else None,
            "lap_times_s": list(self._lap_times),
            "time_s": float(state[compiled.S_TIME]),
            "status": compiled.STATUS_NAMES[status],
            "x": float(state[compiled.S_X]),
            "y": float(state[compiled.S_Y]),
            "heading": heading,
            "heading_rad": heading,
            "lateral_m": float(state[compiled.S_LATERAL]),
            "speed_mps": float(compiled.speed_of(state)),
        }

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(segments, info, car, course)``: this Env's configuration for the compiled path."""
        return self._segments, self._info, self._car, self.course


def _noise_vector(
    where: str, stds: Mapping[str, float] | None, names: Sequence[str]
) -> np.ndarray | None:
    """Per-name standard deviations as a vector in ``names`` order (None when all zero)."""
    if not stds:
        return None
    vector = np.zeros(len(names))
    for key, value in dict(stds).items():
        if key not in names:
            raise ConfigError(f"{where}: unknown name {key!r}; expected one of: {', '.join(names)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ConfigError(f"{where}.{key} must be a number >= 0, got {value!r}")
        vector[names.index(key)] = float(value)
    return vector if vector.any() else None
