"""``macrolab/Torcs-v0`` (simulator ``torcs``): the car of a real TORCS 1.3.7, one decision tick
per step.

The same interface as the built-in ``track_driving``: the same config keys where they mean
something on TORCS, the same movement names, feature names and ``info`` keys, so discretisers,
rewards, the scripted demonstrator and the learners work unchanged. What differs, and why:

* time is TORCS's game clock: a decision tick is 20 or 22 ms (the engine calls its robots every
  10 or 11 physics steps of 2 ms, as its tick check accumulates floating point), so
  ``time_s``, lap and section times come from the clock the robot reports, never from a count
  of ticks; an episode's clock starts at its first observation;
* the car starts from rest on the centreline at ``start_m`` (TORCS's starting grid):
  ``start_speed_mps``, ``start_lateral_m`` and ``start_noise_std`` other than 0 are refused
  (:attr:`TorcsEnv.fixed_start`);
* the gearbox is automatic (the robot shifts), as the action has no gear;
* ``x``, ``y`` and ``heading_rad`` in ``info`` are in the macrolab track's frame (TORCS's
  track-relative position put on the macrolab track), so the scripted demonstrator, which
  projects them on ``env.unwrapped.track``, sees what TORCS sees; TORCS's own coordinates are
  ``torcs_x`` / ``torcs_y``;
* the curvature features come from TORCS's own segment list (asked once from the robot).

The env is built on macrolab's simulator skeleton (:class:`macrolab.simulators.base.DrivingEnv`:
the shared checks, ``reset`` / ``step``); noise comes from the wrappers of
:mod:`macrolab.simulators.noise`, applied by the registered factory :data:`make_env`.
"""

from __future__ import annotations

import bisect
import math
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from macrolab.errors import ConfigError
from macrolab.simulators import common
from macrolab.simulators.base import DrivingEnv, with_noise
from macrolab.simulators.common import FINISHED, OFF_TRACK, RUNNING, TIMEOUT
from macrolab.tracks import Track
from macrolab.units import TICK_MS

from macrolab_torcs.installation import Installation, find_installation
from macrolab_torcs.process import STATE_FIELDS, TorcsError, TorcsProcess, TrackInfo

MAX_YAW_RATE = 50.0  # rad/s: observation bound, far beyond any spin
TOP_SPEED_BOUND_MPS = 120.0  # no TORCS road car goes faster; bounds the speed features
#: TORCS's length and macrolab's may differ by this much before the env refuses the pair.
LENGTH_TOLERANCE_M = 1.0


class TorcsPhysicsWarning(UserWarning):
    """TORCS's physics diverged (a non-finite state); the episode was truncated there."""


def _finite(state: dict[str, float]) -> bool:
    """Every field the env reads is there and finite (a NaN or inf makes the sum non-finite)."""
    try:
        return math.isfinite(sum(map(state.__getitem__, STATE_FIELDS)))
    except KeyError:
        return False


@dataclass(frozen=True)
class TorcsCar:
    """What the scripted demonstrator reads of the car, from TORCS's car file."""

    name: str
    wheelbase_m: float
    steer_lock_rad: float
    mu: float

    @classmethod
    def from_xml(cls, name: str, path: Path) -> TorcsCar:
        """Axle positions, steer lock and the front tyres' mu of a TORCS car file."""
        text = path.read_text(errors="replace")

        def number(section: str, attribute: str) -> float:
            block = re.search(
                rf'<section name="{re.escape(section)}">(.*?)</section>', text, re.DOTALL
            )
            value = block and re.search(
                rf'<attnum name="{re.escape(attribute)}"[^>]*val="([-\d.eE+]+)"', block.group(1)
            )
            if not value:
                raise ConfigError(f"{path}: no {section}/{attribute} in the TORCS car file")
            return float(value.group(1))

        return cls(
            name=name,
            wheelbase_m=number("Front Axle", "xpos") - number("Rear Axle", "xpos"),
            steer_lock_rad=math.radians(number("Steer", "steer lock")),
            mu=number("Front Right Wheel", "mu"),
        )


def default_torcs_track(track: str | Track) -> str:
    """TORCS's name for a macrolab track: ``e_track_5`` -> ``e-track-5``."""
    name = track.name if isinstance(track, Track) else Path(str(track)).stem
    return name.replace("_", "-")


class TorcsEnv(DrivingEnv):
    """TORCS's car on a TORCS track: action ``[steer, accel, brake]`` held for one decision tick.

    Observation: the features of ``track_driving`` (:attr:`feature_names`), from TORCS's state.
    Reward: metres gained along the track in the tick. An episode ends when the section is
    driven (``terminated``, ``info["finished"]``), when the car leaves the track if
    ``terminate_off_track``, or after ``max_time_s`` of game time (``truncated``). Each env owns
    one TORCS process (started on the first ``reset``, restarted in-process on every later
    one); ``close()`` ends it.

    Args:
        track: the macrolab track (name, YAML/XML path or :class:`~macrolab.tracks.Track`)
            giving the section, the frame of ``x``/``y`` and the demonstrator's map; its length
            must match TORCS's to :data:`LENGTH_TOLERANCE_M`.
        torcs_track: TORCS's track name (``None``: the macrolab name with dashes).
        torcs_category: its category (``oval``...; ``None``: found in TORCS's data).
        torcs_car: TORCS car (``car1-trb1``, the class the built-in car imitates).
        section, start_m, end_m, laps, off_track_margin_m, terminate_off_track, max_time_s,
        lookahead_m: as in ``track_driving``.
        start_speed_mps, start_lateral_m: accepted for the shared interface; only 0 (TORCS's
            grid is a standing start on the centreline).
        render_mode: ``None`` only (results-only TORCS has no window).

    The registered factory (:data:`make_env`) also takes ``action_noise_std`` and
    ``observation_noise_std`` as in ``track_driving``, and ``start_noise_std``, only empty.
    """

    metadata = {"render_modes": [], "render_fps": 1000 // TICK_MS}
    fixed_start = "the torcs simulator starts every episode on TORCS's grid"

    def __init__(
        self,
        track: str | Track = "e_track_5",
        torcs_track: str | None = None,
        torcs_category: str | None = None,
        torcs_car: str = "car1-trb1",
        section: str | None = None,
        start_m: float = 0.0,
        end_m: float | None = None,
        laps: int = 1,
        start_speed_mps: float = 0.0,
        start_lateral_m: float = 0.0,
        off_track_margin_m: float = 0.0,
        terminate_off_track: bool = True,
        max_time_s: float | None = None,
        lookahead_m: Sequence[float] = common.DEFAULT_LOOKAHEAD_M,
        render_mode: str | None = None,
        installation: Installation | None = None,
    ) -> None:
        self._check_render_mode(render_mode)
        for key, value in (
            ("start_speed_mps", start_speed_mps),
            ("start_lateral_m", start_lateral_m),
        ):
            if value != 0:
                raise ConfigError(
                    f"simulator.{key}: TORCS's starting grid is a standing start on the "
                    f"centreline, so the torcs simulator takes only 0, got {value!r}"
                )
        super().__init__(
            render_mode=render_mode,
            lookahead_m=lookahead_m,
            start_speed_mps=0.0,
            start_lateral_m=0.0,
            terminate_off_track=terminate_off_track,
        )
        self._set_track_section(track, section, start_m, end_m, laps, max_time_s)
        self.off_track_margin_m = float(off_track_margin_m)

        self.installation = installation or find_installation()
        self.torcs_track = torcs_track or default_torcs_track(track)
        self.installation.track_xml(self.torcs_track, torcs_category)
        self.torcs_category = torcs_category or self.installation.tracks()[self.torcs_track]
        self.car = TorcsCar.from_xml(torcs_car, self.installation.car_xml(torcs_car))
        self._set_observation_bounds(*self._feature_bounds())

        self.torcs: TorcsProcess | None = None
        self._physics_failures = 0  # episodes cut short by a non-finite TORCS state
        self._failed_now = False  # this tick's TORCS state was not finite
        self.torcs_track_info: TrackInfo | None = None
        self._fresh = False  # the process has just started: its first state is unused
        self._state: dict[str, float] = {}
        self._reset_clocks()

    def _check_render_mode(self, render_mode: str | None) -> None:
        if render_mode is not None:
            raise ConfigError(
                f"simulator.render_mode: the torcs simulator runs TORCS without a window "
                f"(results-only); use null, got {render_mode!r}"
            )

    # -- bounds and geometry -------------------------------------------------------------

    def _feature_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        top = TOP_SPEED_BOUND_MPS
        reach = top * self.max_time_s + self.section_length_m
        return common.feature_bounds(
            self.feature_names,
            max_curvature_1pm=common.curvature_bound(self.track.min_radius_m) * 1.5,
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

    def _set_track_info(self, info: TrackInfo) -> None:
        """Check TORCS's track against macrolab's and build the curvature lookup."""
        if abs(info.length_m - self.track.length_m) > LENGTH_TOLERANCE_M:
            raise ConfigError(
                f"simulator.track: macrolab's {self.track.name!r} is {self.track.length_m:.2f} m "
                f"but TORCS's {self.torcs_track!r} is {info.length_m:.2f} m; give the macrolab "
                "track that matches the TORCS one"
            )
        self.torcs_track_info = info
        segments = info.segments
        self._seg_start = [s.start_m for s in segments]
        self._seg_curvature = [
            0.0
            if s.type == "str" or s.radius_m <= 0
            else (1.0 if s.type == "lft" else -1.0) / s.radius_m
            for s in segments
        ]

    def curvature_at(self, s_m: float) -> float:
        """Signed curvature (1/m, positive left) of TORCS's segment at ``s_m`` from the line."""
        assert self.torcs_track_info is not None
        s = s_m % self.torcs_track_info.length_m
        i = bisect.bisect_right(self._seg_start, s) - 1
        return self._seg_curvature[max(i, 0)]

    # -- the simulator's own part of the skeleton ----------------------------------------

    def _start(self, lateral_m: float, speed_mps: float, heading_rad: float) -> None:
        """Put the car on TORCS's grid at the section start (restarting the race in-process);
        the offsets are always 0 (:attr:`fixed_start`)."""
        try:
            if self.torcs is None or not self.torcs.running:
                self._start_torcs()
            if self._fresh:
                state = self._state
                self._fresh = False
            else:
                state = self.torcs.restart()  # type: ignore[union-attr]
        except BaseException:
            self.close()
            raise
        if not _finite(state):
            message = self.torcs.last_message[:300] if self.torcs else b""
            self.close()
            raise TorcsError(f"TORCS's first state of a race is not finite: {message!r}")
        self._reset_clocks()
        self._take(state, first=True)

    def _start_torcs(self) -> None:
        self.close()
        distance = (self.track.length_m - self.start_m) % self.track.length_m
        self.torcs = TorcsProcess(
            self.torcs_track,
            self.torcs_category,
            distance_to_start_m=distance,
            car=self.car.name,
            installation=self.installation,
        )
        self._state = self.torcs.start()
        if self.torcs_track_info is None:
            self._set_track_info(self.torcs.track_info())
        self._fresh = True

    def _tick(self, steer: float, accel: float, brake: float) -> tuple[float, int]:
        """Hold the movement for one decision tick of TORCS (20 or 22 ms)."""
        if self.torcs is None:
            raise TorcsError("TORCS is not running: call reset() first")
        try:
            state = self.torcs.step(steer, accel, brake)
        except BaseException:
            self.close()
            raise
        self._actions.append((steer, accel, brake))
        if not _finite(state):
            return self._physics_failure()
        before = self._progress
        self._take(state, first=False)
        return float(self._progress - before), self._status

    @property
    def physics_failures(self) -> int:
        """Episodes this env cut short because TORCS sent a non-finite state.

        A property, not an attribute: training fingerprints a simulator by its public
        attributes, and a counter must not change that identity.
        """
        return self._physics_failures

    def _physics_failure(self) -> tuple[float, int]:
        """TORCS's simuv2 sent NaN: end the episode as truncated, at the last finite state.

        TORCS's physics occasionally diverges (measured: docs/torcs.md); that is the
        simulator failing, not the driver, so the episode is cut short (``truncated``, status
        ``timeout``, ``info["torcs_physics_failure"]``), not scored as leaving the track. The
        next ``reset()`` restarts the race, which reloads the car.
        """
        self._physics_failures += 1
        folder = os.environ.get("MACROLAB_TORCS_FAILURE_DIR")
        if folder:  # the episode's actions, to replay the divergence (bug reports, tests)
            Path(folder).mkdir(parents=True, exist_ok=True)
            name = f"torcs_failure_{os.getpid()}_{self._physics_failures}.npy"
            np.save(Path(folder) / name, np.asarray(self._actions, dtype=np.float64))
        if self._physics_failures == 1:
            warnings.warn(
                "TORCS's physics sent a non-finite state; the episode is truncated there "
                "(counted in env.unwrapped.physics_failures)",
                TorcsPhysicsWarning,
                stacklevel=4,
            )
        self._status = TIMEOUT
        self._failed_now = True
        return 0.0, TIMEOUT

    def render(self) -> None:  # type: ignore[override]
        """Results-only TORCS has no window; there is nothing to render."""
        return None

    def close(self) -> None:
        """End this env's TORCS process (a later ``reset`` starts a new one)."""
        if self.torcs is not None:
            self.torcs.close()
            self.torcs = None
        self._fresh = False

    # -- internals -----------------------------------------------------------------------

    def _reset_clocks(self) -> None:
        self._failed_now = False
        self._actions: list[tuple[float, float, float]] = []  # this episode's, after noise
        self._progress = 0.0
        self._last_dfs = 0.0
        self._t0 = 0.0
        self._time = 0.0
        self._status = RUNNING
        self._finish_time: float | None = None
        self._lap_times: list[float] = []
        self._lap_start = 0.0
        self._off_track = False
        self._off_track_events = 0
        self._torcs_laps: list[float] = []
        self._laps_seen = 0

    def _take(self, state: dict[str, float], *, first: bool) -> None:
        """Advance the episode's clocks and progress with a TORCS state."""
        self._failed_now = False
        self._state = state
        length = self.torcs_track_info.length_m if self.torcs_track_info else self.track.length_m
        dfs = float(state["distFromStart"])
        if first:
            self._t0 = float(state["time"])
            self._progress = math.remainder(dfs - self.start_m, length)
            self._laps_seen = int(state.get("laps", 0))
            before_time = 0.0
        else:
            before_time = self._time
        before = self._progress
        if not first:
            self._progress += math.remainder(dfs - self._last_dfs, length)
        self._last_dfs = dfs
        self._time = float(state["time"]) - self._t0
        laps = int(state.get("laps", 0))
        if laps > self._laps_seen and state.get("lastLapTime", 0) > 0:
            self._torcs_laps.append(float(state["lastLapTime"]))
        self._laps_seen = laps

        def crossing(target: float) -> float:
            gained = self._progress - before
            fraction = 1.0 if gained <= 0 else (target - before) / gained
            return before_time + min(max(fraction, 0.0), 1.0) * (self._time - before_time)

        while len(self._lap_times) < self.laps and self._progress >= (
            (len(self._lap_times) + 1) * self.track.length_m
        ):
            crossed = crossing((len(self._lap_times) + 1) * self.track.length_m)
            self._lap_times.append(crossed - self._lap_start)
            self._lap_start = crossed
        half_width = 0.5 * float(state.get("width", 2 * self.track.half_width_m))
        off = abs(float(state["toMiddle"])) > half_width + self.off_track_margin_m
        if off and not self._off_track:
            self._off_track_events += 1
        self._off_track = off
        if self._status != RUNNING:
            return
        if not first and self._progress >= self.section_length_m:
            self._status = FINISHED
            self._finish_time = crossing(self.section_length_m)
        elif off and self.terminate_off_track:
            self._status = OFF_TRACK
        elif self._time >= self.max_time_s - 1e-9:
            self._status = TIMEOUT

    def _features(self) -> list[float]:
        state = self._state
        s_torcs = self.start_m + self._progress
        vx, vy = float(state["vx"]), float(state["vy"])
        values = [
            self._progress,
            self._progress / self.section_length_m,
            float(state["toMiddle"]),
            float(state["toMiddle"]) / self.track.half_width_m,
            float(state["yawError"]),
            math.hypot(vx, vy),
            vy,
            float(state["yawRate"]),
            float(state["wheelAngle"]),
            self.curvature_at(s_torcs),
        ]
        return values + [self.curvature_at(s_torcs + d) for d in self.lookahead_m]

    def _info(self) -> dict[str, Any]:
        state = self._state
        s_track = (self.start_m + self._progress) % self.track.length_m
        lateral = float(state["toMiddle"])
        x, y, track_heading = self.track.pose_at(s_track, lateral)
        heading = math.remainder(track_heading + float(state["yawError"]), 2 * math.pi)
        info = common.driving_info(
            progress_m=self._progress,
            track_position_m=s_track,
            status=self._status,
            off_track=self._off_track,
            off_track_events=self._off_track_events,
            section_time_s=self._finish_time,
            lap_times_s=self._lap_times,
            time_s=self._time,
            x=x,
            y=y,
            heading_rad=heading,
            lateral_m=lateral,
            speed_mps=math.hypot(float(state["vx"]), float(state["vy"])),
        )
        info["distance_m"] = self._progress
        info["torcs_physics_failure"] = self._failed_now
        info["torcs_time_s"] = float(state["time"])
        info["torcs_lap_times_s"] = list(self._torcs_laps)
        info["torcs_x"] = float(state["x"])
        info["torcs_y"] = float(state["y"])
        info["gear"] = int(state.get("gear", 0))
        return info


#: The registered factory of ``simulator=torcs`` and ``macrolab/Torcs-v0``: :class:`TorcsEnv`'s
#: parameters plus the noise keys (:func:`~macrolab.simulators.base.with_noise`).
make_env = with_noise(TorcsEnv)

__all__ = ["TorcsCar", "TorcsEnv", "FINISHED", "OFF_TRACK", "RUNNING", "TIMEOUT", "make_env"]
