"""A scripted human-like driver: demonstrations for headless use and CI.

It drives the way people do, not the way a controller does:

- it *plans* like a driver who knows the track: a racing line that uses part of the width
  (inside at the apex) and a speed for every metre, from the grip it dares to use in bends and
  the braking it dares before them;
- it *perceives late*: it acts on what it saw ``reaction_ms`` ago;
- it *holds* its inputs: the wheel and the pedals each change only after a hold of about
  100 ms to 1.5 s (log-normal around ``hold_median_ms``), earlier only when something is
  urgent (the car heads for the edge, or the wheel is far off);
- its inputs are *noisy and quantised*: whole steps of the wheel (``steer_step``, the paper's
  device unit) and of the pedals (``pedal_step``), with noise added before rounding;
- it uses the accelerator *or* the brake, never both, and alternates between them as the speed
  drifts above and below what it wants (the paper's Fig. 3);
- ``skill`` in [0, 1] sets the defaults of all of the above: a more skilled driver reacts
  sooner, holds shorter, is less noisy, uses more of the grip and of the track width.

Reproducible: every random draw comes from a numpy Generator seeded from the race's seed.
The simulator must expose its track (``env.unwrapped.track``, a :class:`macrolab.tracks.Track`)
and, for the steering geometry, its car (``env.unwrapped.car``: ``wheelbase_m``,
``steer_lock_rad``, ``mu``) or the driver's ``wheelbase_m`` / ``steer_lock_rad`` / ``grip_mu``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from macrolab.errors import ConfigError, MacrolabError
from macrolab.units import GRAVITY_MPS2, MOVEMENT_RANGES

if TYPE_CHECKING:  # the simulator's package imports numba: imported where it is used
    from macrolab.simulators.track_driving.car import CarParameters


# parameters that are durations, noise levels or distances: a negative one is a mistake
NON_NEGATIVE = frozenset(
    {
        "reaction_ms",
        "hold_median_ms",
        "steer_noise",
        "pedal_noise",
        "speed_noise_mps",
        "edge_margin_m",
        "lookahead_s",
        "wheelbase_m",
        "steer_lock_rad",
        "grip_mu",
    }
)


@dataclass(frozen=True)
class DriverProfile:
    """The scripted driver's parameters; ``None`` means "from skill" (see :meth:`resolved`).

    Defaults: these fields, the one source of them (``ScriptedDemonstrator``'s signature and
    so ``conf/demonstrator/scripted.yaml``'s schema take theirs from here)."""

    skill: float = 0.8
    reaction_ms: float | None = None
    hold_median_ms: float | None = None
    hold_min_ms: float = 100
    hold_max_ms: float = 1500
    steer_noise: float | None = None
    pedal_noise: float | None = None
    speed_noise_mps: float | None = None
    steer_step: float = 0.02
    pedal_step: float = 0.1
    corner_grip: float | None = None
    brake_grip: float | None = None
    line_width: float | None = None
    limit_grip: float | None = None
    limit_brake: float | None = None
    edge_margin_m: float = 2.5
    lookahead_s: float = 0.9
    wheelbase_m: float | None = None
    steer_lock_rad: float | None = None
    grip_mu: float | None = None

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            optional = "None" in str(field.type)
            if value is None and optional:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
            ):
                kind = "a number or null" if optional else "a number"
                raise ConfigError(f"demonstrator.{field.name} must be {kind}, got {value!r}")
            if field.name in NON_NEGATIVE and value < 0:
                raise ConfigError(f"demonstrator.{field.name} must be >= 0, got {value!r}")
        if not 0.0 <= self.skill <= 1.0:
            raise ConfigError(f"demonstrator.skill must be in [0, 1], got {self.skill!r}")
        if self.limit_grip is not None and not 0 < self.limit_grip <= 2.0:
            raise ConfigError(f"demonstrator.limit_grip must be in (0, 2], got {self.limit_grip!r}")
        if not 20 <= self.hold_min_ms <= self.hold_max_ms:
            raise ConfigError(
                "demonstrator.hold_min_ms must be >= 20 and <= hold_max_ms, got "
                f"{self.hold_min_ms!r} and {self.hold_max_ms!r}"
            )
        for name in ("steer_step", "pedal_step"):
            value = getattr(self, name)
            if not 0 < value <= 1:
                raise ConfigError(f"demonstrator.{name} must be in (0, 1], got {value!r}")
        for name in ("corner_grip", "brake_grip", "line_width", "limit_brake"):
            value = getattr(self, name)
            if value is not None and not 0 < value <= 1.0:
                raise ConfigError(f"demonstrator.{name} must be in (0, 1], got {value!r}")

    def resolved(self) -> DriverProfile:
        """The profile with every ``None`` replaced by its skill-dependent default."""
        s = self.skill

        def pick(value: float | None, default: float) -> float:
            return default if value is None else value

        return DriverProfile(
            skill=s,
            reaction_ms=pick(self.reaction_ms, 260.0 - 120.0 * s),
            hold_median_ms=pick(self.hold_median_ms, 520.0 - 180.0 * s),
            hold_min_ms=self.hold_min_ms,
            hold_max_ms=self.hold_max_ms,
            steer_noise=pick(self.steer_noise, 0.008 + 0.02 * (1 - s)),
            pedal_noise=pick(self.pedal_noise, 0.04 + 0.12 * (1 - s)),
            speed_noise_mps=pick(self.speed_noise_mps, 0.6 + 1.5 * (1 - s)),
            steer_step=self.steer_step,
            pedal_step=self.pedal_step,
            corner_grip=pick(self.corner_grip, 0.70 + 0.15 * s),
            brake_grip=pick(self.brake_grip, 0.55 + 0.25 * s),
            line_width=pick(self.line_width, 0.45 + 0.35 * s),
            limit_grip=pick(self.limit_grip, 0.9 + 0.25 * s),
            limit_brake=pick(self.limit_brake, 0.5 + 0.5 * s),
            edge_margin_m=self.edge_margin_m,
            lookahead_s=self.lookahead_s,
            wheelbase_m=self.wheelbase_m,
            steer_lock_rad=self.steer_lock_rad,
            grip_mu=self.grip_mu,
        )


#: From this width up (E-Track 5's) the driver uses his full share of the grip.
ROOMY_WIDTH_M = 20.0


def narrow_track_caution(width_m: float, skill: float) -> float:
    """The share of his usual grip a driver dares on a track ``width_m`` wide: 1 from 20 m up,
    down to ``1 - (0.35 - 0.15 skill)`` on a track with no room at all (a heuristic of ours)."""
    room = min(max(width_m / ROOMY_WIDTH_M, 0.0), 1.0)
    return 1.0 if room >= 1.0 else 1.0 - (0.35 - 0.15 * skill) * (1.0 - room)


#: In a bend taken at the grip he dares, the share of his braking a driver still has (the
#: friction circle leaves none; engine braking, drag and a light foot remain).
BEND_BRAKE_FLOOR = 0.3

#: A point of the racing line is in a bend from this curvature up (R400): the pedals are gentler
BEND_CURVATURE = 1.0 / 400.0
#: The most brake the driver's pedals give on a straight and in a bend (before the wheel's turn)
STRAIGHT_BRAKE_MAX = 0.6
BEND_BRAKE_MAX = 0.15


def braking_profile(
    curvature: np.ndarray,
    corner_a: float,
    brake_a: float,
    step_m: float,
    circle: bool,
    cap: np.ndarray | None = None,
    fast: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """Speed per point of a closed loop: the bend speed ``sqrt(corner_a / |k|)`` (at most
    90 m/s), lowered so that braking at ``brake_a`` reaches each bend in time.

    With ``circle`` the braking shares the grip with the bend (friction circle): at a point of
    curvature ``k`` passed at ``v`` he brakes at ``brake_a sqrt(1 - (v^2 k / corner_a)^2)``, at
    least ``BEND_BRAKE_FLOOR`` of it. ``cap`` (per point, 1 = none) is the most of ``brake_a``
    his pedals allow there (where it is below 1, the braking is at most that share). ``fast``
    ``(speed, above, below)``: he brakes at ``above`` of ``brake_a`` above ``speed``, at ``below``
    of it below (see ``FAST_BRAKING_MPS``)."""
    v = np.minimum(np.sqrt(corner_a / np.maximum(curvature, 1e-6)), 90.0)
    n = len(v)
    full_a = brake_a
    for _ in range(3):  # braking before each bend, around the closed loop
        for i in range(n - 1, -1, -1):
            ahead = v[(i + 1) % n]
            if fast is not None:
                brake_a = full_a * (fast[1] if ahead > fast[0] else fast[2])
            reach = math.sqrt(ahead * ahead + 2.0 * brake_a * step_m)
            share = 1.0
            if circle and reach < v[i]:
                used = min(1.0, reach * reach * curvature[i] / corner_a)
                share = max(BEND_BRAKE_FLOOR, math.sqrt(1.0 - used * used))
                reach = math.sqrt(ahead * ahead + 2.0 * brake_a * share * step_m)
            if cap is not None and cap[i] < share and reach < v[i]:
                reach = math.sqrt(ahead * ahead + 2.0 * brake_a * cap[i] * step_m)
            if reach < v[i]:
                v[i] = reach
    return v


#: A bend for the pedals is also a gentler curve taken fast: from this share of the grip used
#: sideways up (a heuristic of ours: braking 0.5 at 55 m/s in e-track-4's R690 spins the car)
FAST_BEND_GRIP = 0.3
#: The plan switches to his pedals' braking only where it asks for more than they give by more
#: than this, at the worst point of an approach. Chosen above the largest such gap on the
#: default list of experiment=tracks (6.7 m/s, corkscrew's), so that those tracks plan and drive
#: as before (their demonstrations were in use); the failing tracks' are 10 to 24 m/s
PEDAL_GAP_MPS = 8.0
#: On a demanding track (one with such an approach) the pedals' plan is taken on every approach
#: where it is lower by more than this (spring, race 1 of 10 x 2, left an S-bend entered at
#: 25.5 m/s for 20 planned, on an approach under the 8 m/s gap). 3 was the one value tried: it
#: kept all 15 demanding tracks on at 3 x 1 and spring on at 10 x 2; the default list of
#: experiment=tracks is not demanding (its 8 m/s rule unchanged)
DEMANDING_PEDAL_GAP_MPS = 3.0


def in_bend(curvature: float, speed: float, mu: float, fast: bool = True) -> bool:
    """Whether a point of the line is a bend for the pedals: curvature over ``BEND_CURVATURE``,
    or (with ``fast``) a curve passed at ``speed`` with over ``FAST_BEND_GRIP`` of the grip
    used sideways."""
    k = abs(curvature)
    return k > BEND_CURVATURE or (fast and speed * speed * k > FAST_BEND_GRIP * mu * GRAVITY_MPS2)


def pedal_braking_plan(
    speed: np.ndarray,
    tightest: np.ndarray,
    line_curvature: np.ndarray,
    corner_a: float,
    brake_a: float,
    step_m: float,
    fast_mu: float | None = None,
    gap: float = PEDAL_GAP_MPS,
) -> tuple[np.ndarray, np.ndarray]:
    """``speed`` with its braking in bends at most what the pedals give there
    (``BEND_BRAKE_MAX / STRAIGHT_BRAKE_MAX`` of ``brake_a``), on each approach where that plan
    is lower than ``speed`` by more than ``gap`` (``PEDAL_GAP_MPS``) somewhere; unchanged elsewhere.
    Also the points so changed (a track with any is *demanding*: see ``TrackPlan``). With
    ``fast_mu`` (the grip), a fast curve at ``speed`` is a bend too (see :func:`in_bend`)."""
    k = np.abs(line_curvature)
    bend = k > BEND_CURVATURE
    if fast_mu is not None:
        bend |= speed * speed * k > FAST_BEND_GRIP * fast_mu * GRAVITY_MPS2
    cap = np.where(bend, BEND_BRAKE_MAX / STRAIGHT_BRAKE_MAX, 1.0)
    pedal = braking_profile(tightest, corner_a, brake_a, step_m, True, cap)
    out, changed = speed.copy(), np.zeros(len(speed), bool)
    for run in _runs(pedal < speed):  # each run of points where the pedals' plan is lower
        if float(np.max(speed[run] - pedal[run])) > gap:
            out[run] = pedal[run]
            changed[run] = True
    return out, changed


#: Braking hard above this speed makes the built-in car's rear step out even in a straight line
#: (the load moves to the front axle: at 48 m/s a yaw disturbance dies out under 0.2 brake and
#: grows under 0.5; tests/tracks/braking_stability.py). On a fast braking zone (an approach with
#: a ``FAST_DROP_MPS`` drop, or on a demanding track any from above this speed), above this
#: speed the driver brakes at most ``FAST_BRAKE_MAX``, plans that braking (``FAST_BRAKE_SHARE``
#: of his usual) so he starts earlier, and when the rear steps out eases off a step at a time
#: (down to ``FAST_BRAKE_EASE``) rather than letting go: threshold braking, as people learn it
FAST_BRAKING_MPS = 40.0
FAST_BRAKE_MAX = 0.2
FAST_BRAKE_EASE = 0.1
#: 0.2 brake at 40 to 60 m/s decelerates the built-in car 4.3 to 5.1 m/s^2 (with drag and
#: engine braking), 0.5 to 0.65 of the default driver's ``brake_a`` on a narrow track
FAST_BRAKE_SHARE = 0.5
#: ... and below FAST_BRAKING_MPS on such an approach he plans this share of his usual braking
#: (he still comes off the brake there when the rear steps out, and was late without it)
ZONE_BRAKE_SHARE = 0.7
#: An approach is braked that way where the speed he reaches before it (full throttle from the
#: plan, the car's power and drag) falls by more than this to the bend. Chosen above the largest
#: such drop on the default list of experiment=tracks (alpine-2's 46 -> 13 m/s, 33), so that
#: those tracks plan and drive as before; street-1's is 62 -> 16, spring's 56 -> 16
FAST_DROP_MPS = 36.0
#: On a *very fast* track, one where the car reaches more than this somewhere, every approach
#: that starts above ``FAST_BRAKING_MPS`` is braked that way, as on a demanding track (a
#: heuristic of ours: the ovals' 61 to 68 m/s straights and forza's 68, where braking 0.1 to 0.6
#: at 50 to 54 m/s with the wheel a step or two off centre spun the car). Chosen above the
#: fastest the car reaches on the default list of experiment=tracks (g-track-2's 56.8 m/s,
#: from ``reachable_speed``), so that those tracks plan and drive as before
VERY_FAST_MPS = 60.0
#: On a demanding or very fast track, above ``FAST_BRAKING_MPS``, the driver corrects his wheel
#: early once it is more than this share of a step off what he wants (elsewhere
#: ``0.02 + 0.5 / (5 + speed)``, 1.5 steps at 47 m/s). A heuristic of ours, the one value tried:
#: that fast one step (0.02) asks 0.4 of the grip (0.5 at 47 m/s, 0.7 at 55; kinematic), and
#: ole-road-1's race 2 (10 x 2) held 0.04 for a second where he wanted 0.057 and ran wide off
#: an R300 at 47 m/s; it also kept forza's straights (53 m/s) from weaving
FAST_STEER_SLACK_STEPS = 0.6


def reachable_speed(speed: np.ndarray, step_m: float, car: CarParameters) -> np.ndarray:
    """The speed per point of a closed loop that full throttle reaches under the plan
    ``speed`` (the car's :func:`drive_surplus_n`): where the car will be, not the plan's
    90 m/s on a straight."""
    from macrolab.simulators.track_driving.car import drive_surplus_n

    mass = float(car.mass_kg)
    n = len(speed)
    out = speed.copy()
    for _ in range(2):  # around the closed loop twice: the start's speed comes from the end
        for i in range(n):
            v = float(out[i])
            a = drive_surplus_n(car, v) / mass
            j = (i + 1) % n
            out[j] = min(float(speed[j]), math.sqrt(max(v * v + 2.0 * a * step_m, 0.0)))
    return out


def _runs(mask: np.ndarray) -> list[list[int]]:
    """The runs of ``True`` points of a closed loop (a run may wrap around the end)."""
    n = len(mask)
    if not mask.any():
        return []
    start = int(np.argmin(mask)) if not mask.all() else 0
    runs, run = [], []
    for i in [*((np.arange(n) + start) % n).tolist(), -1]:
        if i >= 0 and mask[i]:
            run.append(i)
        elif run:
            runs.append(run)
            run = []
    return runs


def fast_braking_zones(reach: np.ndarray, demanding: bool = False) -> np.ndarray:
    """The points of the braking zones (where ``reach``, the reachable speed, falls) whose
    speed falls by more than ``FAST_DROP_MPS`` from the zone's start to its end; with
    ``demanding`` (``TrackPlan.demanding`` or ``TrackPlan.very_fast``), every zone that starts
    above ``FAST_BRAKING_MPS``."""
    n = len(reach)
    zones = np.zeros(n, bool)
    for run in _runs(np.roll(reach, -1) < reach - 1e-9):
        entry = float(reach[run[0]])
        if entry - float(reach[(run[-1] + 1) % n]) > FAST_DROP_MPS or (
            demanding and entry > FAST_BRAKING_MPS
        ):
            zones[run] = True
    return zones


def fast_braking_plan(
    speed: np.ndarray, zones: np.ndarray, lighter: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``speed`` with each run of points where ``lighter`` (the plan braked at
    ``FAST_BRAKE_SHARE`` above ``FAST_BRAKING_MPS``) is lower taken from it, where that run
    meets a fast braking zone (``zones``); and the points where he brakes that way (those runs
    and the zones). Unchanged, and no point, on a track with no zone."""
    out, where = speed.copy(), zones.copy()
    for run in _runs(lighter < speed):
        if zones[run].any():
            out[run] = lighter[run]
            where[run] = True
    return out, where


def _apex_line(curvature: np.ndarray, step_m: float) -> np.ndarray:
    """The line's side, in [-1, 1] of the usable half-width: the inside of each bend at its apex,
    following the track's curvature smoothed over about 80 m (a closed loop)."""
    window = max(1, int(round(60.0 / step_m)))
    kernel = np.hanning(2 * window + 1)
    kernel /= kernel.sum()
    padded = np.concatenate((curvature[-window:], curvature, curvature[:window]))
    smooth = np.convolve(padded, kernel, mode="valid")
    peak = max(float(np.max(np.abs(smooth))), 1e-9)
    return np.clip(smooth / peak, -1.0, 1.0)


def _line_curvature(points: np.ndarray, half: int) -> np.ndarray:
    """The curvature of a closed line of points, from its headings, averaged over
    ``2 half + 1`` points."""
    delta = np.roll(points, -1, axis=0) - points
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    seg = np.maximum(np.hypot(delta[:, 0], delta[:, 1]), 1e-6)
    turn = np.angle(np.exp(1j * (np.roll(heading, -1) - heading)))
    curvature = turn / seg
    return np.convolve(
        np.concatenate((curvature[-half:], curvature, curvature[:half])),
        np.ones(2 * half + 1) / (2 * half + 1),
        mode="valid",
    )


class TrackPlan:
    """What the driver knows about the track: a racing line and a target speed per metre.

    With ``car`` (the simulator's car: its power, drag and mass) he also knows how fast the car
    gets on each straight, and so where he brakes from high speed (``fast_braking``)."""

    def __init__(
        self,
        track: Any,
        profile: DriverProfile,
        mu: float,
        step_m: float = 1.0,
        car: Any = None,
    ) -> None:
        self.track = track
        self.length_m = float(track.length_m)
        n = max(8, int(math.ceil(self.length_m / step_m)))
        self.step_m = self.length_m / n
        s = np.arange(n) * self.step_m
        curvature = np.array([track.curvature_at(v) for v in s])
        usable = max(0.0, track.half_width_m - profile.edge_margin_m)
        self.lateral = profile.line_width * usable * _apex_line(curvature, self.step_m)
        points = np.array(
            [track.pose_at(v, lat)[:2] for v, lat in zip(s, self.lateral, strict=True)]
        )
        self.points = points
        half = max(1, int(round(10.0 / self.step_m)))
        line_curvature = _line_curvature(points, half)
        # the tightest curvature within +-10 m, so the speed never rises at a bend's entry
        tightest = np.abs(line_curvature)
        padded = np.concatenate((tightest[-half:], tightest, tightest[:half]))
        tightest = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
        corner_a = profile.corner_grip * mu * GRAVITY_MPS2
        brake_a = profile.brake_grip * mu * GRAVITY_MPS2
        # a narrower track leaves less room to run wide: the driver dares less of the grip
        # (exactly 1 from E-Track 5's 20 m up; the less skilled, the more he keeps back)
        caution = narrow_track_caution(track.width_m, profile.skill)
        corner_a *= caution
        brake_a *= caution
        if caution != 1.0:
            # and no room to widen a short tight bend: the centreline's own curvature counts
            centre = np.abs(curvature)
            padded = np.concatenate((centre[-half:], centre, centre[:half]))
            centre = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
            tightest = np.maximum(tightest, centre)
        # on a narrow track he also brakes within the friction circle: in a bend the grip he
        # uses sideways is not there for braking, so he slows before the bend that leads into a
        # tighter one (a heuristic of ours; E-Track 5, 20 m wide, plans as before)
        circle = caution != 1.0
        self.speed = braking_profile(tightest, corner_a, brake_a, self.step_m, circle)
        # where that plan asks in its bends for far more braking than his pedals give there,
        # he plans that approach with his pedals' braking (issue 16's hairpins; narrow only)
        self.pedal_planned = np.zeros(n, bool)
        if circle:
            self.pedal_planned = pedal_braking_plan(
                self.speed, tightest, line_curvature, corner_a, brake_a, self.step_m
            )[1]
        # a track with such an approach is demanding: his pedals take more care all along it
        # (a fast curve is a bend for them; ScriptedDriver._pedals), and so his plan counts
        # fast curves as bends too; on any other track he plans and drives as before
        self.demanding = bool(self.pedal_planned.any())
        if self.demanding:
            self.speed, self.pedal_planned = pedal_braking_plan(
                self.speed,
                tightest,
                line_curvature,
                corner_a,
                brake_a,
                self.step_m,
                mu,
                DEMANDING_PEDAL_GAP_MPS,
            )
        self._plan_fast_braking(car, tightest, corner_a, brake_a, circle)
        self.curvature = line_curvature
        # the limit: the speed past which the driver sees he is too fast for what is coming
        # (the grip he would dare at most, and the braking he can surely make), looked up
        # ahead; it overrides his pedals only where he is past it (never on E-Track 5 with the
        # default driver: tests/demonstrations/test_any_track_driver.py)
        limit_corner_a = profile.limit_grip * mu * GRAVITY_MPS2 * caution
        limit_brake_a = profile.limit_brake * mu * GRAVITY_MPS2 * caution
        self.limit = braking_profile(tightest, limit_corner_a, limit_brake_a, self.step_m, False)

    def _plan_fast_braking(
        self, car: Any | None, tightest: np.ndarray, corner_a: float, brake_a: float, circle: bool
    ) -> None:
        """On an approach where he brakes from high speed far down (street-1's 62 -> 16 m/s
        into the R16) he brakes lightly while fast, and so earlier (``FAST_BRAKING_MPS``);
        how fast the car gets there takes the car (its power and drag). A track where the car
        reaches over ``VERY_FAST_MPS`` is ``very_fast``: every approach from above
        ``FAST_BRAKING_MPS`` is such a zone there. On a track without such an approach (the
        default list), or without the car, the plan is left as it is."""
        self.fast_braking = np.zeros(len(self.speed), bool)
        self.very_fast = False
        if car is None:
            return
        reach = reachable_speed(self.speed, self.step_m, car)
        self.very_fast = float(np.max(reach)) > VERY_FAST_MPS
        zones = fast_braking_zones(reach, self.demanding or self.very_fast)
        if zones.any():
            fast = (FAST_BRAKING_MPS, FAST_BRAKE_SHARE, ZONE_BRAKE_SHARE)
            lighter = braking_profile(tightest, corner_a, brake_a, self.step_m, circle, fast=fast)
            self.speed, self.fast_braking = fast_braking_plan(
                self.speed, zones, np.minimum(self.speed, lighter)
            )

    def index(self, s_m: float) -> int:
        return int(s_m % self.length_m / self.step_m) % len(self.speed)

    def target_speed(self, s_m: float) -> float:
        return float(self.speed[self.index(s_m)])

    def slowest_speed(self, from_m: float, to_m: float) -> float:
        i, j = self.index(from_m), self.index(to_m)
        if j >= i:
            return float(self.speed[i : j + 1].min())
        return float(min(self.speed[i:].min(), self.speed[: j + 1].min()))

    def curvature_at(self, s_m: float) -> float:
        return float(self.curvature[self.index(s_m)])

    def limit_speed(self, from_m: float, to_m: float) -> float:
        """The lowest limit speed over ``from_m .. to_m`` (see ``limit`` in ``__init__``)."""
        i, j = self.index(from_m), self.index(to_m)
        if j >= i:
            return float(self.limit[i : j + 1].min())
        return float(min(self.limit[i:].min(), self.limit[: j + 1].min()))

    def line_point(self, s_m: float) -> np.ndarray:
        return self.points[self.index(s_m)]

    def in_bend(self, s_m: float, speed: float, mu: float) -> bool:
        """Whether the pedals are in a bend at ``s_m`` (see :func:`in_bend`; a fast curve
        counts only on a demanding track)."""
        return in_bend(float(self.curvature[self.index(s_m)]), speed, mu, self.demanding)


class ScriptedDriver:
    """One driver: call :meth:`reset` at the start of a race, then :meth:`act` every tick."""

    def __init__(self, env: Any, profile: DriverProfile, rng: np.random.Generator) -> None:
        from macrolab.simulators.base import CarSimulator, tick_ms_of, track_of  # env's: imported

        base = env.unwrapped
        self.track = track_of(env)
        if self.track is None:
            raise MacrolabError(
                "the scripted demonstrator needs a simulator that exposes its track "
                "(env.unwrapped.track); this one does not"
            )
        car = base.car if isinstance(base, CarSimulator) else None
        p = profile.resolved()
        self.wheelbase = p.wheelbase_m or getattr(car, "wheelbase_m", None) or 2.6
        self.steer_lock = p.steer_lock_rad or getattr(car, "steer_lock_rad", None) or 0.366
        self.mu = p.grip_mu or getattr(car, "mu", None) or 1.0
        self.profile = p
        self.rng = rng
        # the fast braking zones need the car's power, drag and mass: the built-in car has them
        # (a TORCS car, read from its file for the wheel and the grip, has not: no zones there)
        from macrolab.simulators.track_driving.car import CarParameters

        dynamics = car if isinstance(car, CarParameters) else None
        self.plan = TrackPlan(self.track, p, self.mu, car=dynamics)
        self.dt_ms = int(tick_ms_of(env))
        self.delay_ticks = max(0, int(round(p.reaction_ms / self.dt_ms)))
        self.reset({})

    def reset(self, info: dict[str, Any]) -> None:
        self.percepts: deque[dict[str, float]] = deque(maxlen=self.delay_ticks + 1)
        self.time_ms = 0.0
        self.steer = 0.0
        self.accel = 0.0
        self.brake = 0.0
        self.next_steer_ms = 0.0
        self.next_pedal_ms = 0.0
        self.last_steer_change_ms = -1e9
        self.last_pedal_change_ms = -1e9
        self.segment_hint = -1
        self.limit_ticks = 0  # ticks past the limit speed (the override braked)
        self._last_xy: tuple[float, float] | None = None
        self._heading = 0.0
        if info:
            self.observe(info)

    def observe(self, info: dict[str, Any]) -> None:
        """Take in the state reached after a tick (perceived ``reaction_ms`` later)."""
        x, y = float(info["x"]), float(info["y"])
        if "heading_rad" in info:
            heading = float(info["heading_rad"])
        elif (
            self._last_xy is not None
            and math.hypot(x - self._last_xy[0], y - self._last_xy[1]) > 1e-3
        ):
            heading = math.atan2(y - self._last_xy[1], x - self._last_xy[0])
        else:
            heading = self._heading
        self._heading = heading
        self._last_xy = (x, y)
        position = self.track.project(x, y, heading, hint=self.segment_hint)
        self.segment_hint = position.segment
        self.percepts.append(
            {
                "x": x,
                "y": y,
                "heading": heading,
                "speed": float(info.get("speed_mps", 0.0)),
                "s": position.s_m,
                "lateral": position.lateral_m,
                "heading_error": position.heading_error,
            }
        )

    def _predicted(self) -> dict[str, float]:
        """Where the driver thinks the car is now: its late view, carried forward by the
        reaction time at the speed and turning rate it saw (people anticipate; imperfectly)."""
        seen = self.percepts[0]
        if len(self.percepts) < 2 or self.delay_ticks == 0:
            return {**seen, "yaw_rate": 0.0}
        later = self.percepts[1]
        dt = self.dt_ms / 1000.0
        yaw_rate = (
            math.atan2(
                math.sin(later["heading"] - seen["heading"]),
                math.cos(later["heading"] - seen["heading"]),
            )
            / dt
        )
        horizon = len(self.percepts) * dt
        heading = seen["heading"] + yaw_rate * horizon
        mid = seen["heading"] + 0.5 * yaw_rate * horizon
        travel = seen["speed"] * horizon
        x = seen["x"] + travel * math.cos(mid)
        y = seen["y"] + travel * math.sin(mid)
        return {
            **seen,
            "x": x,
            "y": y,
            "heading": heading,
            "s": seen["s"] + travel * math.cos(seen["heading_error"]),
            "lateral": seen["lateral"] + travel * math.sin(seen["heading_error"]),
            "heading_error": seen["heading_error"] + yaw_rate * horizon,
            "yaw_rate": yaw_rate,
        }

    def _hold_ms(self) -> float:
        p = self.profile
        draw = p.hold_median_ms * math.exp(0.55 * self.rng.standard_normal())
        return _clamp(draw, p.hold_min_ms, p.hold_max_ms)

    def act(self) -> np.ndarray:
        """The movements for the next tick ``[steer, accel, brake]``."""
        p = self.profile
        seen = self._predicted()
        now = self.time_ms
        speed = seen["speed"]

        # steering: pure pursuit of the racing line, from a late view of the car
        lookahead = _clamp(p.lookahead_s * speed, 9.0, 40.0)
        target = self.plan.line_point(seen["s"] + lookahead)
        angle = math.atan2(target[1] - seen["y"], target[0] - seen["x"]) - seen["heading"]
        angle = math.atan2(math.sin(angle), math.cos(angle))
        distance = max(math.hypot(target[1] - seen["y"], target[0] - seen["x"]), 1.0)
        wheel = math.atan(2.0 * self.wheelbase * math.sin(angle) / distance)
        wanted_steer = _clamp(wheel / self.steer_lock, -1.0, 1.0)

        # danger: heading for the edge within half a second
        edge = self.track.half_width_m - 0.5 * p.edge_margin_m
        drift = speed * math.sin(seen["heading_error"]) * 0.5
        danger = abs(seen["lateral"] + drift) > edge
        # the rear stepping out: the car turns faster than the wheel asks for
        expected_yaw = speed * math.tan(self.steer * self.steer_lock) / self.wheelbase
        sliding = speed > 8.0 and abs(seen["yaw_rate"] - expected_yaw) > 0.12
        danger = danger or sliding
        # how far off the wheel may be before the driver corrects early: less at speed
        slack = 0.02 + 0.5 / (5.0 + speed)
        if (self.plan.demanding or self.plan.very_fast) and speed > FAST_BRAKING_MPS:
            slack = min(slack, FAST_STEER_SLACK_STEPS * p.steer_step)  # see the constant
        off_line = abs(wanted_steer - self.steer) > slack

        since_steer = now - self.last_steer_change_ms
        if now >= self.next_steer_ms or ((danger or off_line) and since_steer >= p.hold_min_ms):
            noisy = wanted_steer + p.steer_noise * self.rng.standard_normal()
            new = _quantise(noisy, p.steer_step, MOVEMENT_RANGES["steer"])
            if new != self.steer:
                self.steer = new
                self.last_steer_change_ms = now
            self.next_steer_ms = now + self._hold_ms()

        self._pedals(seen, now, danger, sliding)
        self.time_ms += self.dt_ms
        return np.array([self.steer, self.accel, self.brake], np.float32)

    def _hard_brake(self, speed: float, s_m: float) -> float:
        """How hard the driver brakes when past the limit: as hard as the wheel allows (braking
        with the wheel turned spins the car), and only with the grip that the turn the wheel
        asks for leaves him (friction circle; a heuristic of ours)."""
        bend = self.plan.in_bend(s_m, speed, self.mu)
        most = 0.3 if bend else 0.8
        wheel = abs(math.tan(self.steer * self.steer_lock)) / self.wheelbase
        used = min(1.0, speed * speed * wheel / (self.mu * GRAVITY_MPS2))
        return max(0.1, min(most - 2.0 * abs(self.steer), most * math.sqrt(1.0 - used * used)))

    def _straight_braking(self, s_m: float, speed: float) -> bool:
        """On a fast braking zone (``TrackPlan.fast_braking``), on a straight of the line."""
        i = self.plan.index(s_m)
        return bool(self.plan.fast_braking[i]) and not self.plan.in_bend(s_m, speed, self.mu)

    def _fast_bend(self, speed: float, s_m: float) -> bool:
        """In a bend of the line taken with over ``FAST_BEND_GRIP`` of the grip used sideways."""
        k = abs(self.plan.curvature_at(s_m))
        return k > BEND_CURVATURE and speed * speed * k > FAST_BEND_GRIP * self.mu * GRAVITY_MPS2

    def _pedals(self, seen: dict[str, float], now: float, danger: bool, sliding: bool) -> None:
        """Set the accelerator and brake for this tick (held, noisy, quantised; hard braking
        when past the limit)."""
        p = self.profile
        speed = seen["speed"]
        # pedals: the speed wanted a little ahead (where the car will be when the foot acts)
        # the slowest speed wanted over the next second (where the car will be when the foot acts)
        wanted_speed = self.plan.slowest_speed(seen["s"], seen["s"] + speed * 1.0 + 5.0)
        error = wanted_speed - speed
        since_pedal = now - self.last_pedal_change_ms
        urgent = (error < -4.0 and self.brake == 0.0) or (
            danger and (self.accel > 0.3 or self.brake > 0)
        )
        # past the limit for what is coming within the reaction time: brake hard, now
        too_fast = speed > self.plan.limit_speed(seen["s"], seen["s"] + 5.0)
        # on a fast braking zone's straight, over FAST_BRAKING_MPS, he brakes lightly and eases
        # off when the rear steps out instead of letting go (TrackPlan.fast_braking)
        fast = speed > FAST_BRAKING_MPS and self._straight_braking(seen["s"], speed)
        eased = max(FAST_BRAKE_EASE, self.brake - p.pedal_step)
        if too_fast:
            self.limit_ticks += 1
            if since_pedal >= p.hold_min_ms or self.brake == 0.0:
                # off the brake while the rear steps out (braking on keeps the spin going); on
                # a fast braking zone he eases off instead, and otherwise brakes lightly there
                if sliding:
                    hard = eased if fast else 0.0
                else:
                    hard = self._hard_brake(speed, seen["s"])
                    if fast:
                        hard = min(hard, FAST_BRAKE_MAX)
                hard = _quantise(hard, p.pedal_step, MOVEMENT_RANGES["brake"])
                if (0.0, hard) != (self.accel, self.brake):
                    self.accel, self.brake = 0.0, hard
                    self.last_pedal_change_ms = now
                self.next_pedal_ms = now + p.hold_min_ms
        elif (
            self.plan.demanding
            and self.brake > BEND_BRAKE_MAX
            and self._fast_bend(speed, seen["s"])
        ):
            # turning into a fast bend with the brake still on: he comes off it to a bend's
            # braking at once (held braking there spins the car; wheel-2's R300 at 43 m/s)
            self.brake = _quantise(BEND_BRAKE_MAX, p.pedal_step, MOVEMENT_RANGES["brake"])
            self.last_pedal_change_ms = now
        elif now >= self.next_pedal_ms or (urgent and since_pedal >= p.hold_min_ms):
            noise = p.pedal_noise * self.rng.standard_normal()
            # people misjudge their speed a little at every decision
            error += p.speed_noise_mps * self.rng.standard_normal()
            # in a bend the tyres' grip is mostly used sideways: gentler pedals, or the car spins
            # and never brake hard with the wheel turned
            bend = self.plan.in_bend(seen["s"], speed, self.mu)
            turned = abs(self.steer)
            accel_max = min(0.5 if bend else 1.0, max(0.3, 1.0 - 3.0 * turned))
            most = BEND_BRAKE_MAX if bend else STRAIGHT_BRAKE_MAX
            brake_max = min(most, max(0.1, 0.6 - 5.0 * turned))
            if fast:
                brake_max = min(brake_max, FAST_BRAKE_MAX)
            if sliding and fast and error < -1.5:
                accel, brake = 0.0, eased
            elif sliding:
                accel, brake = 0.2, 0.0
            elif danger and error < 2.0:
                accel, brake = 0.0, 0.0
            elif error > 1.0:
                accel, brake = min(accel_max, 0.45 + 0.18 * error + noise), 0.0
            elif error < -1.5:
                accel, brake = 0.0, min(brake_max, 0.3 - 0.15 * error + noise)
            else:
                accel, brake = max(0.0, 0.25 + 0.1 * error + noise), 0.0
            accel = _quantise(accel, p.pedal_step, MOVEMENT_RANGES["accel"])
            brake = _quantise(brake, p.pedal_step, MOVEMENT_RANGES["brake"])
            if accel > 0 and brake > 0:
                brake = 0.0
            if (accel, brake) != (self.accel, self.brake):
                self.accel, self.brake = accel, brake
                self.last_pedal_change_ms = now
            self.next_pedal_ms = now + self._hold_ms()


def _quantise(value: float, step: float, bounds: tuple[float, float]) -> float:
    value = _clamp(value, *bounds)
    q = round(round(value / step) * step, 10)
    return _clamp(q, *bounds) + 0.0


def _clamp(value: float, low: float, high: float) -> float:
    return float(min(max(value, low), high))
