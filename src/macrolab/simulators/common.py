"""What the driving simulators share: status codes, config checks, action and feature spaces,
section clocks and the ``info`` dict.

``track_driving``, ``pymunk``, ``highway_racetrack`` and the TORCS plugin's ``torcs`` offer one
interface (the same config keys, movement names, feature names and ``info`` keys); the helpers
that make them agree live here and the skeleton that calls them in
:mod:`macrolab.simulators.base`, so a fix to, say, the lap clock reaches all four. This module
imports nothing of a simulator (the status codes are defined here, and the compiled step imports
them), so it sits below every simulator module.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any, TypeVar

import numpy as np
from gymnasium import spaces

from macrolab.config import is_number
from macrolab.errors import ConfigError, MacrolabError
from macrolab.tracks import DEFAULT_SECTION, Track
from macrolab.units import GRAVITY_MPS2, TICK_S

log = logging.getLogger(__name__)

# Episode status codes (``info["status"]`` is the name; the compiled step returns the code).
RUNNING = 0
FINISHED = 1
OFF_TRACK = 2
TIMEOUT = 3
STATUS_NAMES = ("running", "finished", "off_track", "timeout")

#: Names of the start offsets (``start_noise_std`` keys, ``reset(options={"start_offsets":
#: ...})`` keys), in the order the simulators take them.
START_NOISE_NAMES: tuple[str, ...] = ("lateral_m", "speed_mps", "heading_rad")

#: The fixed observation features, in the order of the compiled step's ``F_*`` indices (units
#: in the names; fractions are of the section length and of the half width).
BASE_FEATURE_NAMES: tuple[str, ...] = (
    "progress_m",
    "progress_frac",
    "lateral_m",
    "lateral_frac",
    "heading_error_rad",
    "speed_mps",
    "lateral_speed_mps",
    "yaw_rate_radps",
    "wheel_angle_rad",
    "curvature_1pm",
)

DEFAULT_LOOKAHEAD_M: tuple[float, ...] = (25.0, 50.0, 100.0)


def lookahead_feature_name(distance_m: float) -> str:
    """``curvature_ahead_<d>m_1pm``: the signed curvature ``d`` metres ahead."""
    return f"curvature_ahead_{f'{float(distance_m):g}'.replace('.', 'p')}m_1pm"


def feature_names(lookahead_m: tuple[float, ...] = DEFAULT_LOOKAHEAD_M) -> tuple[str, ...]:
    """The observation's feature names for these lookahead distances."""
    return BASE_FEATURE_NAMES + tuple(lookahead_feature_name(d) for d in lookahead_m)


#: Feature names with the default lookahead distances.
FEATURE_NAMES: tuple[str, ...] = feature_names()


#: Bounds are widened by this factor so values exactly on them (pi, full lock) stay inside
#: after float32 rounding.
BOUND_PAD = 1 + 1e-6

_Dataclass = TypeVar("_Dataclass")


# -- config checks ----------------------------------------------------------------------------


def check_render_mode(render_mode: str | None, render_modes: Sequence[str]) -> None:
    """Raise a ConfigError unless ``render_mode`` is ``None`` or one of ``render_modes``."""
    if render_mode is not None and render_mode not in render_modes:
        raise ConfigError(
            f"simulator.render_mode must be one of {list(render_modes)} or null, "
            f"got {render_mode!r}"
        )


def check_lookahead(lookahead_m: Sequence[float]) -> tuple[float, ...]:
    """``lookahead_m`` as a tuple of floats, checked to be increasing distances > 0."""
    lookahead = tuple(float(d) for d in lookahead_m)
    if any(not d > 0 for d in lookahead) or list(lookahead) != sorted(lookahead):
        raise ConfigError(
            f"simulator.lookahead_m must be increasing distances > 0, got {list(lookahead)}"
        )
    return lookahead


def check_laps(laps: Any) -> int:
    """``laps`` checked to be a whole number >= 1."""
    if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
        raise ConfigError(f"simulator.laps must be a whole number >= 1, got {laps!r}")
    return laps


def resolve_max_time_s(max_time_s: Any, section_length_m: float) -> float:
    """The episode time limit: ``max_time_s``, or 30 s + 1 s per 5 m of section when ``None``."""
    if max_time_s is None:
        max_time_s = 30.0 + section_length_m / 5.0
    if (
        isinstance(max_time_s, bool)
        or not isinstance(max_time_s, int | float)
        or not max_time_s > 0
    ):
        raise ConfigError(f"simulator.max_time_s must be > 0, got {max_time_s!r}")
    return float(max_time_s)


#: The track the grid discretiser's track-relative bin edges are written for: E-Track 5, half
#: width 10 m, its bends R100, driven by the default car (mu 1.2: sqrt(mu g R) = 34.3 m/s).
REFERENCE_HALF_WIDTH_M = 10.0
REFERENCE_CORNER_RADIUS_M = 100.0
REFERENCE_MU = 1.2


def corner_speed_mps(mu: float, radius_m: float) -> float:
    """The grip-limited speed of a steady bend: ``sqrt(mu g R)`` (no downforce, flat)."""
    return math.sqrt(mu * GRAVITY_MPS2 * radius_m)


def section_min_radius_m(track: Track, start_m: float, length_m: float) -> float:
    """The tightest arc radius on ``length_m`` of track from ``start_m`` (the whole track's
    tightest when the stretch has no arc; inf for a track of straights)."""
    table, _ = track.arrays()
    radii = []
    for i, seg in enumerate(track.segments):
        if seg.type == "str":
            continue
        a = float(table[i, 0]) - start_m  # SEG_START relative to the section start
        for lap_offset in (0.0, track.length_m, -track.length_m):
            lo = a + lap_offset
            if lo < length_m and lo + seg.length_m > 0.0:
                radii.append(seg.radius_m)
                break
    return min(radii) if radii else track.min_radius_m


def wrapper_attr(env: Any, name: str, default: Any = None) -> Any:
    """``env.get_wrapper_attr(name)``: the attribute from the outermost wrapper or the simulator
    that has it, through any wrappers (``default`` when none has it)."""
    getter = getattr(env, "get_wrapper_attr", None)  # an env that is no gymnasium.Env has none
    if getter is None:
        return getattr(env, name, default)
    try:
        return getter(name)
    except AttributeError:
        return default


def track_scales(env: Any) -> dict[str, float]:
    """How this simulator's track and section compare with E-Track 5's, for track-relative bins.

    ``half_width``: the track's half width over E-Track 5's 10 m. ``corner_speed``: the
    grip-limited speed ``sqrt(mu g R)`` of the section's tightest bend with this car, over
    E-Track 5's (R100, mu 1.2). Both are exactly 1.0 on E-Track 5 with the default car, so its
    bins stay the numbers written in conf/discretiser/grid.yaml. Empty for a simulator without a
    macrolab track.
    """
    track = wrapper_attr(env, "track")
    if not isinstance(track, Track):
        return {}
    start = float(wrapper_attr(env, "start_m", 0.0))
    length = float(wrapper_attr(env, "section_length_m", track.length_m))
    car = wrapper_attr(env, "car")
    mu = float(getattr(car, "mu", REFERENCE_MU) or REFERENCE_MU)
    radius = section_min_radius_m(track, start, length)
    reference = corner_speed_mps(REFERENCE_MU, REFERENCE_CORNER_RADIUS_M)
    corner = corner_speed_mps(mu, radius) if math.isfinite(radius) else 2.0 * reference
    return {
        "half_width": track.half_width_m / REFERENCE_HALF_WIDTH_M,
        "corner_speed": corner / reference,
    }


#: E-Track 5's default section ends here (conf/tracks/e_track_5.yaml, ``default``).
E_TRACK_5_END_M = 390.0


def _warn_e_track_5_end(track: Track, start_m: float, end_m: float) -> None:
    corners = track.corners()
    inside = [i for i, c in enumerate(corners) if c.start_m <= end_m <= c.end_m]
    where = f"inside its corner {inside[0] + 1}" if inside else "outside its corners"
    own = track.section(DEFAULT_SECTION)
    log.warning(
        "simulator.end_m %g m is E-Track 5's section end; on %s it ends %s (after %d corners); "
        "this track's own section is simulator.section=default (%g -> %g m)",
        end_m,
        track.name,
        where,
        sum(c.end_m <= end_m for c in corners),
        own.start_m,
        own.end_m,
    )


def track_section(
    track: Track, section: str | None, start_m: float, end_m: float | None, laps: int
) -> tuple[float, float | None, float]:
    """``(start_m, end_m, section_length_m)`` of an episode on a macrolab track.

    A named ``section`` overrides ``start_m`` / ``end_m``, except ``default`` (the track's own
    default section, :meth:`~macrolab.tracks.Track.section`), which yields to an explicit
    ``end_m``; ``end_m=None`` means ``laps`` whole laps from ``start_m`` (closed tracks only).
    E-Track 5's section end (390 m from the start line) given on another track gets a one-line
    warning saying where it ends there.
    """
    if section == DEFAULT_SECTION and end_m is not None:
        section = None
    if section is not None:
        named = track.section(str(section))
        start_m, end_m = named.start_m, named.end_m
    elif end_m is not None and float(end_m) == E_TRACK_5_END_M and track.name != "E-Track 5":
        _warn_e_track_5_end(track, float(start_m), float(end_m))
    if end_m is None:
        check_laps(laps)
        if not track.closed:
            raise ConfigError(
                f"simulator.end_m: track {track.name!r} is open, so it has no laps; give end_m"
            )
        track.check_section(float(start_m), float(start_m), where="simulator")
        section_length = laps * track.length_m
    else:
        section_length = track.check_section(float(start_m), float(end_m), where="simulator")
    return float(start_m), None if end_m is None else float(end_m), float(section_length)


def noise_vector(
    where: str, stds: Mapping[str, float] | None, names: Sequence[str]
) -> np.ndarray | None:
    """Per-name standard deviations as a vector in ``names`` order (None when all zero)."""
    if not stds:
        return None
    names = list(names)
    vector = np.zeros(len(names))
    for key, value in dict(stds).items():
        if key not in names:
            raise ConfigError(f"{where}: unknown name {key!r}; expected one of: {', '.join(names)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ConfigError(f"{where}.{key} must be a number >= 0, got {value!r}")
        vector[names.index(key)] = float(value)
    return vector if vector.any() else None


def check_car_numbers(parameters: Any, may_be_zero: Sequence[str] = ()) -> None:
    """One line unless every field of a car-parameters dataclass is a finite number > 0 (>= 0
    for the fields in ``may_be_zero``) and ``substeps`` is whole: the checks both cars share."""
    for item in fields(parameters):
        value = getattr(parameters, item.name)
        if not is_number(value):
            raise ConfigError(f"simulator.car.{item.name} must be a number, got {value!r}")
        allow_zero = item.name in may_be_zero
        if not (value >= 0 if allow_zero else value > 0) or not math.isfinite(value):
            bound = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"simulator.car.{item.name} must be {bound}, got {value!r}")
    substeps = getattr(parameters, "substeps", 1)
    if int(substeps) != substeps:
        raise ConfigError(f"simulator.car.substeps must be a whole number, got {substeps}")


def parameters_from_config(
    cls: type[_Dataclass], config: _Dataclass | Mapping[str, Any] | None
) -> _Dataclass:
    """Build a parameters dataclass from a ``simulator.car`` node, naming any unknown key (an
    instance already built, such as the signature's default, is taken as it is)."""
    if isinstance(config, cls):
        return config
    config = dict(config or {})
    known = {item.name for item in fields(cls)}  # type: ignore[arg-type]
    for key in config:
        if key not in known:
            raise ConfigError(
                f"simulator.car: unknown key {key!r}; accepted keys: {', '.join(sorted(known))}"
            )
    return cls(**config)


# -- spaces, actions, observations --------------------------------------------------------------


def movement_space() -> spaces.Box:
    """The action space ``[steer, accel, brake]``: steer in [-1, 1], pedals in [0, 1]."""
    return spaces.Box(
        np.array([-1.0, 0.0, 0.0], np.float32),
        np.array([1.0, 1.0, 1.0], np.float32),
        dtype=np.float32,
    )


def checked_movement(action: Any) -> np.ndarray:
    """``action`` as a float64 vector, checked to be 3 finite numbers (one line otherwise)."""
    movement = np.asarray(action, dtype=np.float64).reshape(-1)
    if movement.shape != (3,) or not np.all(np.isfinite(movement)):
        raise MacrolabError(
            f"action must be 3 finite numbers [steer, accel, brake], got {action!r}"
        )
    return movement


def held_movement(action: Any, space: spaces.Box) -> tuple[float, float, float]:
    """``(steer, accel, brake)`` for one tick: checked and clipped to ``space``.

    Three finite numbers take a fast path (plain floats, no arrays): the same numbers as the
    checked path for a tenth of its cost, which counts at thousands of ticks a second
    (docs/torcs.md, "Throughput"); anything else goes through :func:`checked_movement`."""
    if isinstance(action, list | tuple | np.ndarray) and len(action) == 3 and np.ndim(action) == 1:
        steer, accel, brake = float(action[0]), float(action[1]), float(action[2])
        if math.isfinite(steer + accel + brake):
            low, high = space.low.tolist(), space.high.tolist()
            return (min(max(steer, low[0]), high[0]), min(max(accel, low[1]), high[1]),
                    min(max(brake, low[2]), high[2]))  # fmt: skip
    steer, accel, brake = (
        float(m) for m in np.clip(checked_movement(action), space.low, space.high)
    )
    return steer, accel, brake


def curvature_bound(min_radius_m: float) -> float:
    """Largest |curvature| [1/m] on a track whose tightest bend has this radius (inf: straight)."""
    return 1.0 / min_radius_m if math.isfinite(min_radius_m) else 0.0


def feature_bounds(
    feature_names: Sequence[str],
    *,
    max_curvature_1pm: float,
    wheel_lock_rad: float,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """float32 ``(low, high)`` of the observation Box.

    Heading error, wheel angle and every curvature feature are bounded by the geometry (padded
    by :data:`BOUND_PAD`), speed is >= 0; ``bounds`` adds or overrides features by name; the
    rest are unbounded.
    """
    k = max_curvature_1pm * BOUND_PAD
    angle = math.pi * BOUND_PAD
    lock = wheel_lock_rad * BOUND_PAD
    by_name: dict[str, tuple[float, float]] = {
        "heading_error_rad": (-angle, angle),
        "speed_mps": (0.0, np.inf),
        "wheel_angle_rad": (-lock, lock),
        "curvature_1pm": (-k, k),
    }
    by_name.update(bounds or {})
    low = np.full(len(feature_names), -np.inf, np.float32)
    high = np.full(len(feature_names), np.inf, np.float32)
    for i, name in enumerate(feature_names):
        if name in by_name:
            low[i], high[i] = by_name[name]
        elif name.startswith("curvature_ahead_"):
            low[i], high[i] = -k, k
    return low, high


# -- section clock and info -------------------------------------------------------------------


def crossing_time_s(ticks: int, before_m: float, after_m: float, target_m: float) -> float:
    """When progress passed ``target_m`` during tick ``ticks`` (from ``before_m`` to
    ``after_m``), interpolated inside the tick (s)."""
    gained = after_m - before_m
    fraction = 1.0 if gained <= 0 else (target_m - before_m) / gained
    return (ticks - 1 + min(max(fraction, 0.0), 1.0)) * TICK_S


def record_laps(
    lap_times_s: list[float],
    lap_start_s: float,
    *,
    laps: int,
    lap_length_m: float,
    ticks: int,
    before_m: float,
    after_m: float,
) -> float:
    """Append the laps completed in the last tick to ``lap_times_s``; returns the new lap start."""
    laps_done = len(lap_times_s)
    while laps_done < laps and after_m >= (laps_done + 1) * lap_length_m:
        crossed = crossing_time_s(ticks, before_m, after_m, (laps_done + 1) * lap_length_m)
        lap_times_s.append(crossed - lap_start_s)
        lap_start_s = crossed
        laps_done += 1
    return lap_start_s


def tick_status(
    *,
    progress_m: float,
    before_m: float,
    section_length_m: float,
    failed: bool,
    ticks: int,
    max_ticks: int,
) -> tuple[int, float | None]:
    """``(status, section_time_s)`` after tick ``ticks``: finished first (with the section
    time interpolated inside the tick), then failed (off the track, when that ends the
    episode), then out of time; the section time is ``None`` unless finished."""
    if progress_m >= section_length_m:
        return FINISHED, crossing_time_s(ticks, before_m, progress_m, section_length_m)
    if failed:
        return OFF_TRACK, None
    if ticks >= max_ticks:
        return TIMEOUT, None
    return RUNNING, None


def terminated_truncated(status: int) -> tuple[bool, bool]:
    """gymnasium's ``(terminated, truncated)`` for a status code."""
    return status in (FINISHED, OFF_TRACK), status == TIMEOUT


def driving_info(
    *,
    progress_m: float,
    track_position_m: float,
    status: int,
    off_track: bool,
    off_track_events: int,
    section_time_s: float | None,
    lap_times_s: Sequence[float],
    time_s: float,
    x: float,
    y: float,
    heading_rad: float,
    lateral_m: float,
    speed_mps: float,
    stalled: bool = False,
) -> dict[str, Any]:
    """The ``info`` dict every driving simulator returns (``section_time_s`` once finished;
    ``stalled`` where a stall ended the episode, which then also counts as ``off_track``)."""
    finished = status == FINISHED
    return {
        "progress_m": progress_m,
        "track_position_m": track_position_m,
        "finished": finished,
        "off_track": off_track,
        "off_track_events": off_track_events,
        "section_time_s": section_time_s if finished else None,
        "lap_times_s": list(lap_times_s),
        "time_s": time_s,
        "status": STATUS_NAMES[status],
        "x": x,
        "y": y,
        "heading": heading_rad,
        "heading_rad": heading_rad,
        "lateral_m": lateral_m,
        "speed_mps": speed_mps,
        "stalled": stalled,
    }


def section_marks_m(start_m: float, end_m: float | None) -> list[float]:
    """Where the renderer marks the section: its start (unless a lap from the start line) and end."""
    marks = [] if end_m is None and start_m == 0.0 else [start_m]
    if end_m is not None:
        marks.append(end_m)
    return marks
