"""The skeleton every driving simulator shares: :class:`DrivingEnv` and :func:`with_noise`.

``track_driving``, ``pymunk``, ``highway_racetrack`` and the TORCS plugin's ``torcs`` are
subclasses of :class:`DrivingEnv`. The base class holds the constructor checks they share (render
mode, start speed, lookahead, section and time limit, with the same one-line errors), the action
space, and ``reset`` / ``step``:

* ``reset``: seed, :meth:`DrivingEnv._before_start`, then :meth:`DrivingEnv._start` with the
  episode's start offsets (``options["start_offsets"]``, see
  :func:`~macrolab.simulators.noise.start_offsets`), or :meth:`DrivingEnv._start_at` when
  ``options["start_pose"]`` starts it part-way along the section (an exploring start,
  :class:`StartPose`), then observe;
* ``step``: check and clip the action, :meth:`DrivingEnv._tick` (the physics; returns the reward
  and the status), then observe;
* :meth:`DrivingEnv._end_tick`: the end of a ``_tick`` whose physics keeps ``_progress_m`` and
  ``_ticks`` (``pymunk``, ``highway_racetrack``): the status and section time
  (:func:`~macrolab.simulators.common.tick_status`), kept for ``_info``, and the reward.

A subclass keeps only what is its own: the physics (``_start``, ``_tick``), the features
(``_features``) and the ``info`` dict (``_info``), its observation bounds and its rendering.

Noise is not a constructor parameter: :func:`with_noise` turns a simulator class into the
factory that is registered (and made by ``gymnasium.make``): it takes the class's parameters
plus ``action_noise_std``, ``observation_noise_std`` and ``start_noise_std``, and puts the built
simulator inside the matching wrappers of :mod:`macrolab.simulators.noise`.
"""

from __future__ import annotations

import inspect
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol, TypeVar, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from macrolab.config import is_number
from macrolab.errors import ConfigError, MacrolabError
from macrolab.simulators import common, noise
from macrolab.tracks import Track, load_track
from macrolab.units import DRIVING_MOVEMENTS, TICK_MS, TICK_S

# --- a simulator's optional members (checked with isinstance on ``env.unwrapped``) ----------


@runtime_checkable
class TickingSimulator(Protocol):
    """A simulator that says its tick length (optional: without, a tick is
    :data:`~macrolab.units.TICK_MS`); see :func:`tick_ms_of`."""

    tick_ms: int


@runtime_checkable
class TrackedSimulator(Protocol):
    """A simulator on a macrolab :class:`~macrolab.tracks.Track` (optional; the scripted driver,
    the keyboard's map and the demo file's track name need it)."""

    track: Track


@runtime_checkable
class TrackSimulator(TrackedSimulator, Protocol):
    """A simulator on a macrolab track section (optional; the main job needs one): ``track``
    and the section's ``section_length_m``."""

    section_length_m: float


@runtime_checkable
class LappingSimulator(Protocol):
    """A simulator that says how many laps an episode drives (optional: without, one)."""

    laps: int


@runtime_checkable
class CarSimulator(Protocol):
    """A simulator that exposes its car's parameters (optional; the scripted driver reads its
    grip and steering geometry, falling back to its own defaults)."""

    car: Any


#: The ``reset`` option that starts an episode part-way along the section: a :class:`StartPose`
#: (or a mapping of its fields).
START_POSE_OPTION = "start_pose"


@dataclass(frozen=True)
class StartPose:
    """Where an exploring start puts the car: ``progress_m`` along the section (0: its start),
    ``lateral_m`` left of the centreline, moving at ``speed_mps``, pointing ``heading_rad`` off
    the track's direction (start offsets, :mod:`macrolab.simulators.noise`, add to the last
    three)."""

    progress_m: float
    lateral_m: float = 0.0
    speed_mps: float = 0.0
    heading_rad: float = 0.0

    @classmethod
    def of(cls, value: StartPose | Mapping[str, Any]) -> StartPose:
        """A pose from ``reset``'s option (a pose or a mapping of its fields), checked."""
        if isinstance(value, StartPose):
            return value
        names = [f.name for f in fields(cls)]
        numbers = isinstance(value, Mapping) and all(is_number(v) for v in value.values())
        if not numbers or "progress_m" not in value or any(k not in names for k in value):
            raise ConfigError(
                f"reset options {START_POSE_OPTION!r} must map progress_m (and optionally "
                f"{', '.join(names[1:])}) to numbers, got {value!r}"
            )
        return cls(**{key: float(v) for key, v in value.items()})


@runtime_checkable
class ExploringStartSimulator(Protocol):
    """A simulator that can start an episode part-way along its section (optional;
    ``training.exploring_starts`` needs it): ``sample_start(rng)`` draws a pose from the
    generator, and ``reset(options={"start_pose": pose})`` starts the episode there."""

    def sample_start(self, rng: np.random.Generator) -> StartPose: ...


def track_of(env: gym.Env) -> Track | None:
    """The macrolab track ``env``'s simulator drives (:class:`TrackedSimulator`), or None."""
    track = env.unwrapped.track if isinstance(env.unwrapped, TrackedSimulator) else None
    return track if isinstance(track, Track) else None


def tick_ms_of(env: gym.Env) -> int | float:
    """The tick length of ``env``'s simulator in ms (:data:`~macrolab.units.TICK_MS` when it
    does not say)."""
    base = env.unwrapped
    return base.tick_ms if isinstance(base, TickingSimulator) else TICK_MS


#: Points of the car's path the track renderer draws behind it.
TRAIL_POINTS = 5000

Env = TypeVar("Env", bound="DrivingEnv")


class DrivingEnv(gym.Env):
    """A car driven with ``[steer, accel, brake]`` held for one tick per step (see module doc).

    Observation: a float32 Box of the named track-relative features (:attr:`feature_names`),
    clipped to the space. Reward: metres gained along the track in the tick.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 1000 // TICK_MS}
    movement_names: tuple[str, ...] = DRIVING_MOVEMENTS
    tick_ms: int = TICK_MS
    #: Why the start cannot be moved (start noise and offsets refused), or None when it can.
    fixed_start: str | None = None
    #: Whether the features can leave the observation bounds (then they are clipped to them);
    #: False where they stay inside by construction, which saves the clip on every tick.
    clip_observation: bool = True

    def __init__(
        self,
        *,
        render_mode: str | None,
        lookahead_m: Sequence[float],
        start_speed_mps: float,
        start_lateral_m: float,
        terminate_off_track: bool,
    ) -> None:
        self._check_render_mode(render_mode)
        self.render_mode = render_mode
        if not start_speed_mps >= 0:
            raise ConfigError(f"simulator.start_speed_mps must be >= 0, got {start_speed_mps!r}")
        self.start_speed_mps = float(start_speed_mps)
        self.start_lateral_m = float(start_lateral_m)
        self.terminate_off_track = bool(terminate_off_track)
        self.lookahead_m: tuple[float, ...] = common.check_lookahead(lookahead_m)
        self.feature_names: tuple[str, ...] = common.feature_names(self.lookahead_m)
        self.action_space = common.movement_space()
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_POINTS)
        self._renderer: Any = None

    # -- constructor pieces --------------------------------------------------------------

    def _check_render_mode(self, render_mode: str | None) -> None:
        common.check_render_mode(render_mode, self.metadata["render_modes"])

    def _set_section(
        self,
        start_m: float,
        end_m: float | None,
        section_length_m: float,
        laps: int,
        max_time_s: float | None,
    ) -> None:
        """The episode's section and time limit (``max_time_s=None``: by section length)."""
        self.start_m = float(start_m)
        self.end_m = None if end_m is None else float(end_m)
        self.section_length_m = float(section_length_m)
        self.laps = int(laps)
        self.max_time_s = common.resolve_max_time_s(max_time_s, self.section_length_m)
        self.max_ticks = int(round(self.max_time_s / TICK_S))

    def _set_track_section(
        self,
        track: str | Track,
        section: str | None,
        start_m: float,
        end_m: float | None,
        laps: int,
        max_time_s: float | None,
    ) -> None:
        """Load the macrolab track and set the section on it (:func:`common.track_section`)."""
        self.track: Track = track if isinstance(track, Track) else load_track(track)
        start, end, length = common.track_section(self.track, section, start_m, end_m, laps)
        self._set_section(start, end, length, laps, max_time_s)

    def _set_observation_bounds(self, low: np.ndarray, high: np.ndarray) -> None:
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    # -- gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the car at the section start, or at ``options["start_pose"]`` (a
        :class:`StartPose`), plus ``options["start_offsets"]``, if given."""
        super().reset(seed=seed)
        self._before_start()
        pose = (options or {}).get(START_POSE_OPTION)
        offsets = noise.start_offsets(options, self.np_random)
        if self.fixed_start and any(offsets):
            raise MacrolabError(f"reset options {noise.START_OFFSETS_OPTION!r}: {self.fixed_start}")
        if pose is None:
            self._start(*offsets)
        else:
            self._start_at(StartPose.of(pose), *offsets)
        self._trail.clear()
        self._mark_trail()
        return self._emit()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``[steer, accel, brake]`` for one tick."""
        steer, accel, brake = common.held_movement(action, self.action_space)
        reward, status = self._tick(steer, accel, brake)
        self._mark_trail()
        terminated, truncated = common.terminated_truncated(status)
        observation, info = self._emit()
        return observation, float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: uint8[H, W, 3] frame; ``human``: a window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        return self._render()

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- what a simulator provides -------------------------------------------------------

    def _before_start(self) -> None:
        """Work of ``reset`` after seeding and before the start offsets are drawn."""

    def _start(self, lateral_m: float, speed_mps: float, heading_rad: float) -> None:
        """Put the car at the section start, moved by these offsets; clear the clocks."""
        raise NotImplementedError

    def _start_at(
        self, pose: StartPose, lateral_m: float, speed_mps: float, heading_rad: float
    ) -> None:
        """Put the car at ``pose`` part-way along the section, moved by these offsets (a
        simulator that can: an exploring start); clear the clocks."""
        raise MacrolabError(
            f"reset options {START_POSE_OPTION!r}: the {type(self).__name__} simulator cannot "
            "start part-way along its section"
        )

    def _tick(self, steer: float, accel: float, brake: float) -> tuple[float, int]:
        """Advance one tick holding the (checked, clipped) movement: ``(reward, status)``."""
        raise NotImplementedError

    def _features(self) -> Sequence[float] | np.ndarray:
        """The feature values in :attr:`feature_names` order."""
        raise NotImplementedError

    def _info(self) -> dict[str, Any]:
        """The ``info`` dict (:func:`common.driving_info` plus the simulator's own keys)."""
        raise NotImplementedError

    def _pose(self) -> tuple[float, float, float]:
        """``(x, y, heading)`` of the car on :attr:`track`, for the track renderer."""
        raise NotImplementedError

    def _caption(self) -> str:
        """The track renderer's caption."""
        return self.track.name

    # -- shared internals ----------------------------------------------------------------

    def _end_tick(self, before_m: float, *, failed: bool) -> tuple[float, int]:
        """End a tick the physics has advanced (``_ticks`` counted, ``_progress_m`` moved from
        ``before_m``): keep its status and section time (:func:`common.tick_status`) for
        ``_info`` in ``_status`` / ``_section_time_s``, and return ``(reward, status)``, the
        reward being the metres gained. ``failed``: the car failed this tick (off the track or
        on a wall) and that ends the episode."""
        self._status, self._section_time_s = common.tick_status(
            progress_m=self._progress_m,
            before_m=before_m,
            section_length_m=self.section_length_m,
            failed=failed,
            ticks=self._ticks,
            max_ticks=self.max_ticks,
        )
        return self._progress_m - before_m, self._status

    def _emit(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation (float32, clipped to the space) and ``info``; draws a human frame."""
        observation = np.asarray(self._features(), dtype=np.float64).astype(np.float32)
        space = self.observation_space
        if self.clip_observation:  # np.clip's values, in place, at half its cost on short vectors
            np.minimum(
                np.maximum(observation, space.low, out=observation), space.high, out=observation
            )
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return observation, info

    def _mark_trail(self) -> None:
        if self.render_mode is not None:
            x, y, _ = self._pose()
            self._trail.append((float(x), float(y)))

    def _render(self) -> np.ndarray | None:
        """Draw with the track renderer: the track map, the car and its trail."""
        if self._renderer is None:
            from macrolab.simulators.rendering import TrackRenderer

            marks = common.section_marks_m(self.start_m, self.end_m)
            self._renderer = TrackRenderer(
                self.track, self.render_size_px, section_marks_m=marks, **self._window()
            )
        x, y, heading = self._pose()
        args = (float(x), float(y), float(heading), self._trail)
        if self.render_mode == "rgb_array":
            return self._renderer.rgb_array(*args, caption=self._caption())
        self._renderer.show(*args, caption=self._caption(), fps=self.metadata["render_fps"])
        return None

    def _window(self) -> dict[str, str]:
        """Keyword arguments of the track renderer's window (its title)."""
        return {}


def with_noise(cls: type[Env]) -> Callable[..., gym.Env]:
    """The registered factory of a simulator class: its parameters plus the noise keys.

    The factory checks the noise keys (:func:`~macrolab.simulators.noise.noise_stds`, against
    the class's movement names and the feature names of ``lookahead_m``) before it builds the
    simulator, then wraps it (:func:`~macrolab.simulators.noise.wrap_noise`); without noise it
    returns the simulator itself. Its signature, name, module and docstring are the class's, so
    the registry, ``macrolab components`` and the config checks see one component.
    """
    signature = inspect.signature(cls)
    lookahead_default = signature.parameters.get("lookahead_m")
    default_lookahead = (
        lookahead_default.default if lookahead_default is not None else common.DEFAULT_LOOKAHEAD_M
    )

    def factory(**config: Any) -> gym.Env:
        stds_config = {key: config.pop(key, None) for key in noise.NOISE_KEYS}
        lookahead = common.check_lookahead(config.get("lookahead_m", default_lookahead))
        stds = noise.noise_stds(
            stds_config,
            movement_names=cls.movement_names,
            feature_names=common.feature_names(lookahead),
            fixed_start=cls.fixed_start,
        )
        return noise.wrap_noise(cls(**config), stds)

    noise_parameters = [
        inspect.Parameter(
            key, inspect.Parameter.KEYWORD_ONLY, default={}, annotation=NOISE_ANNOTATION
        )
        for key in noise.NOISE_KEYS
        if key not in signature.parameters
    ]
    factory.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[*signature.parameters.values(), *noise_parameters],
        return_annotation="gym.Env",
    )
    factory.__annotations__ = {
        **{p.name: p.annotation for p in signature.parameters.values()},
        **{p.name: p.annotation for p in noise_parameters},
        "return": "gym.Env",
    }
    for attribute in ("__module__", "__name__", "__qualname__", "__doc__"):
        setattr(factory, attribute, getattr(cls, attribute))
    factory.simulator_class = cls  # type: ignore[attr-defined]
    return factory


#: The annotation of the noise keys in a factory's signature (a mapping of names to stds).
NOISE_ANNOTATION = "Mapping[str, float] | None"
