"""``macrolab/TrackDriving-v0``: a TORCS-style car on a TORCS track, one 20 ms tick per step.

The physics is the compiled step of :mod:`macrolab.simulators.track_driving.compiled`; this Env
puts it on the simulator skeleton (:class:`~macrolab.simulators.base.DrivingEnv`: checks,
``reset`` / ``step``, rendering) and keeps the lap clock for ``info``. Noise is added around it
by the wrappers of :mod:`macrolab.simulators.noise` (the registered factory, :data:`make_env`,
applies them from the config).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from macrolab.config import is_number
from macrolab.errors import ConfigError
from macrolab.simulators import common
from macrolab.simulators.base import DrivingEnv, StartPose, with_noise
from macrolab.simulators.track_driving import compiled
from macrolab.simulators.track_driving.car import (
    CarParameters,
    grip_limited_speeds,
    top_speed_mps,
)
from macrolab.tracks import Track

#: The car of the signature's default (its fields are the ``simulator.car`` defaults).
DEFAULT_CAR = CarParameters()

MAX_YAW_RATE = 50.0  # rad/s: observation bound, far beyond any spin


class TrackDrivingEnv(DrivingEnv):
    """A bicycle-model car on a track: action ``[steer, accel, brake]`` held for one tick.

    Observation: a flat float32 Box of named track-relative features (:attr:`feature_names`,
    see :func:`~macrolab.simulators.track_driving.compiled.feature_names`). Reward: metres
    gained along the track in the tick. An episode ends when the section is driven
    (``terminated``, ``info["finished"]``), when the car leaves the track if
    ``terminate_off_track`` (``terminated``, ``info["off_track"]``), when it stalls if
    ``stall_s`` is set (as leaving the track, with ``info["stalled"]``), or after ``max_time_s``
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
        stall_s: end the episode as if the car left the track once it has been slower than
            ``stall_speed_mps`` for this many seconds in a row (a car stopped with no reverse
            gear may have no way on); ``None`` (default): no stall ending.
        stall_speed_mps: the speed below which the car counts as standing still.
        lookahead_m: distances ahead for the ``curvature_ahead_<d>m_1pm`` features.
        car: car parameters (:class:`~macrolab.simulators.track_driving.car.CarParameters`).
        render_mode: ``"rgb_array"`` or ``"human"``.
        render_size_px: side of the square rendering.

    The registered factory (:data:`make_env`) also takes ``action_noise_std``,
    ``observation_noise_std`` and ``start_noise_std`` (:mod:`macrolab.simulators.noise`).
    """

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
        stall_s: float | None = None,
        stall_speed_mps: float = compiled.DEFAULT_STALL_SPEED_MPS,
        lookahead_m: Sequence[float] = compiled.DEFAULT_LOOKAHEAD_M,
        car: CarParameters | Mapping[str, Any] | None = DEFAULT_CAR,
        render_mode: str | None = None,
        render_size_px: int = 600,
    ) -> None:
        super().__init__(
            render_mode=render_mode,
            lookahead_m=lookahead_m,
            start_speed_mps=start_speed_mps,
            start_lateral_m=start_lateral_m,
            terminate_off_track=terminate_off_track,
        )
        self._set_track_section(track, section, start_m, end_m, laps, max_time_s)
        self.car = CarParameters.from_config(car)
        self.off_track_margin_m = float(off_track_margin_m)
        if stall_s is not None and not (is_number(stall_s) and stall_s > 0):
            raise ConfigError(f"simulator.stall_s must be null or > 0 s, got {stall_s!r}")
        if not (is_number(stall_speed_mps) and stall_speed_mps >= 0):
            raise ConfigError(f"simulator.stall_speed_mps must be >= 0, got {stall_speed_mps!r}")
        self.stall_s = None if stall_s is None else float(stall_s)
        self.stall_speed_mps = float(stall_speed_mps)
        self.render_size_px = int(render_size_px)

        self._segments, self._info_table = self.track.arrays()
        self._car = self.car.to_array()
        self.course = compiled.make_course(
            self.track,
            start_m=self.start_m,
            section_length_m=self.section_length_m,
            off_track_margin_m=self.off_track_margin_m,
            terminate_off_track=self.terminate_off_track,
            max_time_s=self.max_time_s,
            lookahead_m=self.lookahead_m,
            stall_s=self.stall_s,
            stall_speed_mps=self.stall_speed_mps,
        )
        self.state = compiled.new_state()
        self._features_out = np.zeros(len(self.feature_names))
        self._set_observation_bounds(*self._feature_bounds())
        self._lap_times: list[float] = []
        self._start_speed_profile: tuple[np.ndarray, np.ndarray] | None = None
        self._start(0.0, 0.0, 0.0)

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

    # -- the simulator's own part of the skeleton ----------------------------------------

    def _start(self, lateral_m: float, speed_mps: float, heading_rad: float) -> None:
        self._place(0.0, self.start_lateral_m + lateral_m, self.start_speed_mps + speed_mps,
                    heading_rad)  # fmt: skip

    def _start_at(
        self, pose: StartPose, lateral_m: float, speed_mps: float, heading_rad: float
    ) -> None:
        if not 0.0 <= pose.progress_m < self.section_length_m:
            raise ConfigError(
                f"reset options 'start_pose': progress_m must be in [0, "
                f"{self.section_length_m:g}) m (the section), got {pose.progress_m!r}"
            )
        self._place(pose.progress_m, pose.lateral_m + lateral_m, pose.speed_mps + speed_mps,
                    pose.heading_rad + heading_rad)  # fmt: skip

    def _place(self, progress_m: float, lateral_m: float, speed_mps: float, heading: float) -> None:
        compiled.reset(self.state, self._segments, self._info_table, self.course, lateral_m,
                       max(speed_mps, 0.0), heading, progress_m)  # fmt: skip
        self._lap_times = []

    #: Exploring starts (:meth:`sample_start`): the share of the half width either side of the
    #: centreline they start on, and the range of the grip-limited speed they start at. Our
    #: choice (a heuristic, not tuned): on the track and not faster than the bends ahead allow.
    START_LATERAL_SHARE = 0.5
    START_SPEED_SHARE = (0.5, 1.0)

    def sample_start(self, rng: np.random.Generator) -> StartPose:
        """An exploring start: uniform along the section, uniform on the middle half of the
        track, aligned with it, at a uniform share of :attr:`START_SPEED_SHARE` of the
        grip-limited speed there (:func:`~.car.grip_limited_speeds`: as fast as the car gets
        from the section's start and can still slow for the bends ahead); draws 3 doubles."""
        progress = float(rng.random()) * self.section_length_m
        lateral = (2.0 * float(rng.random()) - 1.0) * self.START_LATERAL_SHARE
        low, high = self.START_SPEED_SHARE
        share = low + (high - low) * float(rng.random())
        positions, speeds = self._start_speeds()
        speed = share * float(np.interp(progress, positions, speeds))
        return StartPose(progress, lateral * self.track.half_width_m, speed, 0.0)

    def _start_speeds(self) -> tuple[np.ndarray, np.ndarray]:
        """The grip-limited speed from the section's start along it and 500 m beyond (the bends
        after its end still count near the end), by metre of progress; computed once."""
        if self._start_speed_profile is None:
            step = 1.0
            positions = np.arange(0.0, self.section_length_m + 500.0 + step, step)
            curvature = [self.track.curvature_at(self.start_m + s) for s in positions]
            speeds = grip_limited_speeds(
                self.car, np.asarray(curvature), step, self.start_speed_mps
            )
            self._start_speed_profile = (positions, speeds)
        return self._start_speed_profile

    def _tick(self, steer: float, accel: float, brake: float) -> tuple[float, int]:
        state = self.state
        before = state[compiled.S_PROGRESS]
        laps_before = state[compiled.S_LAPS_DONE]
        status = compiled.step_tick(
            state,
            steer,
            accel,
            brake,
            self._segments,
            self._info_table,
            self._car,
            self.course,
        )
        if state[compiled.S_LAPS_DONE] > laps_before:
            self._lap_times.append(float(state[compiled.S_LAST_LAP_TIME]))
        return float(state[compiled.S_PROGRESS] - before), int(status)

    def _features(self) -> np.ndarray:
        compiled.observe(
            self.state, self._segments, self._info_table, self.course, self._features_out
        )
        return self._features_out

    def _info(self) -> dict[str, Any]:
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
            stalled=bool(state[compiled.S_STALLED] > 0.5),
        )

    def _pose(self) -> tuple[float, float, float]:
        state = self.state
        return state[compiled.S_X], state[compiled.S_Y], state[compiled.S_HEADING]

    def _caption(self) -> str:
        state = self.state
        return (
            f"{self.track.name}  t={state[compiled.S_TIME]:6.2f} s  "
            f"v={compiled.speed_of(state) * 3.6:5.1f} km/h  "
            f"{state[compiled.S_PROGRESS]:7.1f}/{self.section_length_m:.0f} m"
        )

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(segments, info, car, course)``: this Env's configuration for the compiled path."""
        return self._segments, self._info_table, self._car, self.course


#: The registered factory of ``simulator=track_driving`` and ``macrolab/TrackDriving-v0``:
#: :class:`TrackDrivingEnv`'s parameters plus the noise keys (:func:`~macrolab.simulators.base.with_noise`).
make_env = with_noise(TrackDrivingEnv)
