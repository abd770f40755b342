"""Recording a demonstration tick by tick, from any registered simulator.

:class:`RecordingWrapper` wraps a simulator (a gymnasium Env with the macrolab simulator
protocol) and logs, for every tick, the movements actually applied and the state reached
(position, progress, lateral offset, speed). One :class:`RaceLog` per episode ("race"). The
movements feed segmentation (the paper's Primitive Action Collector); the states let the
experiment compare paths (the paper's Fig. 6) and time the demonstrator on a section.

Row ``i`` of a log is tick ``i``: the movements held from ``t_ms[i]`` for one tick, and the state
at the end of that tick (time ``t_ms[i] + dt_ms``). The state at ``t = 0`` (after ``reset``) is
kept in :attr:`RaceLog.start`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.units import DRIVING_MOVEMENTS, MOVEMENT_RANGES, TICK_MS

#: State columns logged per tick, in file order. ``progress_m`` is the simulator's own progress
#: (for the built-in simulator: metres driven since the episode's start); ``distance_m`` is the
#: position along the track from its start line, unwrapped across laps (``lap * length + s``),
#: the axis section times use.
STATE_FIELDS: tuple[str, ...] = (
    "x",
    "y",
    "progress_m",
    "distance_m",
    "lateral_m",
    "speed_mps",
)


@dataclass
class RaceLog:
    """One race (episode) of a demonstration, tick by tick.

    Attributes:
        t_ms: int64[T], the start time of each tick (0, dt, 2 dt, ...).
        movements: float32[T, M], the movements applied during each tick, normalised units.
        states: name -> float64[T], the state at the end of each tick (see :data:`STATE_FIELDS`);
            empty for telemetry that carries movements only.
        lap: int32[T], laps completed at the end of each tick (-1 where unknown).
        start: the state at ``t = 0`` (name -> float), same names as ``states``.
        lap_times_s: the time of each completed lap.
        finished: the race reached its end (all laps, or the end of the section).
        off_track: the race ended by leaving the track.
        movement_names: the M movement names.
        dt_ms: the tick length.
    """

    t_ms: np.ndarray
    movements: np.ndarray
    states: dict[str, np.ndarray] = field(default_factory=dict)
    lap: np.ndarray | None = None
    start: dict[str, float] = field(default_factory=dict)
    lap_times_s: list[float] = field(default_factory=list)
    finished: bool = False
    off_track: bool = False
    movement_names: tuple[str, ...] = DRIVING_MOVEMENTS
    dt_ms: int = TICK_MS

    def __len__(self) -> int:
        return len(self.t_ms)

    @property
    def duration_s(self) -> float:
        """Length of the race in seconds."""
        return len(self) * self.dt_ms / 1000.0

    def state(self, name: str) -> np.ndarray:
        """One state column, with a clear error when the log does not carry it."""
        from macrolab.errors import MacrolabError

        if name not in self.states:
            have = ", ".join(self.states) or "none (movements only)"
            raise MacrolabError(f"this demonstration has no per-tick {name!r}; it has: {have}")
        return self.states[name]

    @property
    def x(self) -> np.ndarray:
        return self.state("x")

    @property
    def y(self) -> np.ndarray:
        return self.state("y")

    @property
    def progress_m(self) -> np.ndarray:
        return self.state("progress_m")

    @property
    def distance_m(self) -> np.ndarray:
        return self.state("distance_m")

    @property
    def lateral_m(self) -> np.ndarray:
        return self.state("lateral_m")

    @property
    def speed_mps(self) -> np.ndarray:
        return self.state("speed_mps")

    def state_times_s(self) -> np.ndarray:
        """float64[T + 1]: the time of the start state and of each tick's end state."""
        return np.concatenate(([0.0], (self.t_ms + self.dt_ms) / 1000.0))

    def section_times(self, start_m: float, end_m: float, track_length_m: float) -> np.ndarray:
        """Time of every passage of this race through the section ``start_m .. end_m``.

        ``start_m`` and ``end_m`` are progress along the lap (metres from the start line); a
        section with ``end_m < start_m`` runs across the start line. A passage counts from the
        moment the car's distance along the track crosses the section's start to the moment it
        crosses its end (linear interpolation between ticks); passages begun before the race
        started (the car starts inside the section) are skipped.
        """
        distance = np.concatenate(([self.start.get("distance_m", np.nan)], self.distance_m))
        if np.isnan(distance[0]):
            distance[0] = distance[1]
        times = self.state_times_s()
        length = (end_m - start_m) % track_length_m or track_length_m
        passages: list[float] = []
        lap = 0
        while True:
            entry = lap * track_length_m + start_m
            exit_ = entry + length
            lap += 1
            if entry < distance[0] - 1e-9:
                continue
            t_entry = _crossing_time(distance, times, entry)
            t_exit = _crossing_time(distance, times, exit_)
            if t_entry is None or t_exit is None:
                break
            passages.append(t_exit - t_entry)
        return np.asarray(passages, np.float64)

    def distances_in(self, start_m: float, seconds: float, track_length_m: float) -> np.ndarray:
        """How far the car drives in ``seconds`` from each time it passes ``start_m`` (m)."""
        distance = np.concatenate(([self.start.get("distance_m", np.nan)], self.distance_m))
        if np.isnan(distance[0]):
            distance[0] = distance[1]
        times = self.state_times_s()
        out: list[float] = []
        lap = 0
        while True:
            entry = lap * track_length_m + start_m
            lap += 1
            if entry < distance[0] - 1e-9:
                continue
            t_entry = _crossing_time(distance, times, entry)
            if t_entry is None or t_entry + seconds > times[-1]:
                break
            out.append(float(np.interp(t_entry + seconds, times, distance)) - entry)
        return np.asarray(out, np.float64)


def _crossing_time(distance: np.ndarray, times: np.ndarray, target: float) -> float | None:
    """The first time ``distance`` reaches ``target`` (interpolated), or None if it never does."""
    reached = np.flatnonzero(distance >= target)
    if len(reached) == 0:
        return None
    i = int(reached[0])
    if i == 0:
        return float(times[0])
    d0, d1 = distance[i - 1], distance[i]
    fraction = 0.0 if d1 == d0 else (target - d0) / (d1 - d0)
    return float(times[i - 1] + fraction * (times[i] - times[i - 1]))


def track_length_of(env: gym.Env) -> float | None:
    """The track length of a simulator, if it exposes one (used to unwrap progress): its own
    ``track_length_m`` or ``length_m``, else its macrolab track's (``TrackedSimulator``)."""
    # here: reading logs needs no simulator
    from macrolab.simulators.base import track_of
    from macrolab.simulators.common import wrapper_attr

    for attribute in ("track_length_m", "length_m"):
        value = wrapper_attr(env, attribute)
        if isinstance(value, int | float):
            return float(value)
    track = track_of(env)
    return None if track is None else float(track.length_m)


class RecordingWrapper(gym.Wrapper):
    """Log every tick of every episode of a simulator as a :class:`RaceLog`.

    The movements logged are the ones applied (the action clipped to each movement's range),
    so a log replays exactly. An episode's log is appended to :attr:`races` when it ends
    (terminated or truncated); :meth:`current_log` gives the race in progress, and a ``reset``
    in mid-episode discards it (only races that ended are kept).
    """

    def __init__(self, env: gym.Env, *, track_length_m: float | None = None) -> None:
        super().__init__(env)
        from macrolab.simulators.common import wrapper_attr  # here: reading logs needs no simulator

        self.movement_names: tuple[str, ...] = tuple(
            wrapper_attr(env, "movement_names", DRIVING_MOVEMENTS)
        )
        self.dt_ms = int(wrapper_attr(env, "tick_ms", TICK_MS))
        self.track_length_m = track_length_m if track_length_m else track_length_of(env)
        low = np.array([MOVEMENT_RANGES.get(n, (-np.inf, np.inf))[0] for n in self.movement_names])
        high = np.array([MOVEMENT_RANGES.get(n, (-np.inf, np.inf))[1] for n in self.movement_names])
        self._low, self._high = low, high
        self.races: list[RaceLog] = []
        self._reset_buffers()
        self._recording = False

    def _reset_buffers(self) -> None:
        self._movements: list[np.ndarray] = []
        self._states: dict[str, list[float]] = {name: [] for name in STATE_FIELDS}
        self._laps: list[int] = []
        self._start: dict[str, float] = {}
        self._lap_offset = 0.0
        self._last_progress: float | None = None
        self._last_info: dict[str, Any] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self._reset_buffers()
        self._recording = True
        self._start = self._state_of(info)
        self._last_info = dict(info)
        return observation, info

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        applied = np.clip(np.asarray(action, dtype=np.float64), self._low, self._high)
        observation, reward, terminated, truncated, info = self.env.step(applied.astype(np.float32))
        self._movements.append(applied.astype(np.float32))
        state = self._state_of(info)
        for name in STATE_FIELDS:
            self._states[name].append(state.get(name, np.nan))
        self._laps.append(len(info.get("lap_times_s", ())) if "lap_times_s" in info else -1)
        self._last_info = dict(info)
        if terminated or truncated:
            self._finish(info, finished=bool(info.get("finished", terminated)))
        return observation, reward, terminated, truncated, info

    def _state_of(self, info: dict[str, Any]) -> dict[str, float]:
        state: dict[str, float] = {}
        for name in ("x", "y", "lateral_m", "speed_mps"):
            if name in info:
                state[name] = float(info[name])
        if "progress_m" in info:
            state["progress_m"] = float(info["progress_m"])
        # distance from the start line across laps: the lap position unwrapped (simulators that
        # report progress from a section start give the lap position as track_position_m)
        if "distance_m" in info:
            state["distance_m"] = float(info["distance_m"])
        elif "track_position_m" in info:
            state["distance_m"] = self._unwrap(float(info["track_position_m"]))
        elif "progress_m" in info:
            state["distance_m"] = self._unwrap(float(info["progress_m"]))
        return state

    def _unwrap(self, progress: float) -> float:
        """Distance along the track across laps, from progress that wraps at the line."""
        length = self.track_length_m
        if self._last_progress is not None and length:
            if progress < self._last_progress - length / 2:
                self._lap_offset += length
            elif progress > self._last_progress + length / 2:
                self._lap_offset -= length
        self._last_progress = progress
        return self._lap_offset + progress

    def current_log(self) -> RaceLog:
        """The race in progress, as logged so far."""
        return self._build(self._last_info, finished=False)

    def _build(self, info: dict[str, Any], *, finished: bool) -> RaceLog:
        n = len(self._movements)
        movements = (
            np.stack(self._movements).astype(np.float32)
            if n
            else np.zeros((0, len(self.movement_names)), np.float32)
        )
        states = {
            name: np.asarray(values, np.float64)
            for name, values in self._states.items()
            if n and not np.all(np.isnan(np.asarray(values, np.float64)))
        }
        return RaceLog(
            t_ms=np.arange(n, dtype=np.int64) * self.dt_ms,
            movements=movements,
            states=states,
            lap=np.asarray(self._laps, np.int32),
            start={k: v for k, v in self._start.items() if k in states},
            lap_times_s=[float(t) for t in info.get("lap_times_s", ())],
            finished=finished,
            off_track=bool(info.get("off_track", False)),
            movement_names=self.movement_names,
            dt_ms=self.dt_ms,
        )

    def _finish(self, info: dict[str, Any], *, finished: bool) -> None:
        self.races.append(self._build(info, finished=finished))
        self._recording = False
        self._reset_buffers()

    def discard_current(self) -> None:
        """Forget the race in progress (a person quitting mid-race)."""
        self._recording = False
        self._reset_buffers()
