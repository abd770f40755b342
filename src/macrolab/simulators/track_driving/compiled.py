"""The built-in simulator's physics as numba code over arrays: the compiled path.

The gymnasium :class:`~macrolab.simulators.track_driving.env.TrackDrivingEnv` steps through
these same functions, so the Env and a compiled training loop drive one car with one meaning.
Call them from your own ``@njit`` code; nothing here touches Python objects per tick.

Arrays (all float64, built once in Python)
------------------------------------------
``segments, info``
    the track, from :meth:`macrolab.tracks.Track.arrays` (layout in :mod:`macrolab.tracks.kernels`).
``car``
    float64[N_CAR], from :meth:`CarParameters.to_array` (layout: ``CAR_*`` in
    :mod:`~macrolab.simulators.track_driving.car`).
``course``
    float64[N_COURSE_BASE + n_lookahead], the episode: from :func:`make_course`. Columns
    ``C_START_S`` (section start along the track, m), ``C_SECTION_LENGTH`` (m to drive),
    ``C_LAP_LENGTH`` (track length, m), ``C_OFF_TRACK_LIMIT`` (|lateral| beyond which the car is
    off the track: half width + margin, m), ``C_TERMINATE_OFF_TRACK`` (1.0: leaving ends the
    episode), ``C_MAX_TIME`` (s, then the status is TIMEOUT), ``C_TICK_S`` (0.02),
    ``C_N_LOOKAHEAD``, ``C_STALL_S`` and ``C_STALL_SPEED`` (a stall: 0 s is none), then the
    lookahead distances (m) for the ``curvature_ahead_*`` features.
``state``
    float64[N_STATE], one car; layout ``S_*`` below. Fill it with :func:`reset`.

Functions
---------
``reset(state, segments, info, course, lateral_m, speed_mps, heading_offset_rad, progress_m)``
    put the car ``progress_m`` along the section (0: at its start; more: an exploring start),
    ``lateral_m`` left of the centreline, aligned with the track plus ``heading_offset_rad``,
    moving at ``speed_mps``; clears the clocks (progress counts on from ``progress_m``).
``step_tick(state, steer, accel, brake, segments, info, car, course) -> int``
    advance one 20 ms tick holding ``[steer, accel, brake]`` (normalised: steer in [-1, 1],
    positive = left; pedals in [0, 1]; clipped here) and return the status: ``RUNNING``,
    ``FINISHED`` (section done; ``state[S_FINISH_TIME]`` is its time, interpolated inside the
    tick), ``OFF_TRACK`` (left the track and ``C_TERMINATE_OFF_TRACK`` is set, or stalled) or
    ``TIMEOUT``.
``hold(state, steer, accel, brake, n_ticks, segments, info, car, course) -> (int, int)``
    repeat ``step_tick`` up to ``n_ticks`` times (the executor holding one primitive), stopping
    at the first status other than RUNNING; returns ``(status, ticks_run)``.
``observe(state, segments, info, course, out)``
    write the observation into ``out`` (float64[n_features]) in :func:`feature_names` order:
    the ``F_*`` indices, then one ``curvature_ahead_<d>m_1pm`` per lookahead distance.

A lap is completed each time progress passes a multiple of the track length; then
``state[S_LAPS_DONE]`` grows by one and ``state[S_LAST_LAP_TIME]`` holds that lap's time.
Leaving the track is counted in ``state[S_OFF_TRACK_EVENTS]`` (each time the car goes off).

A stall, when ``C_STALL_S`` > 0: the car slower than ``C_STALL_SPEED`` m/s for ``C_STALL_S``
seconds in a row (``state[S_SLOW_S]`` counts them) ends the episode as leaving the track does:
status ``OFF_TRACK``, ``S_IS_OFF_TRACK`` set (so a reward charges its off-track penalty on that
tick) and ``S_STALLED`` set, which tells the two apart. A car stopped on the track with no
reverse gear may have no way on (docs/tracks.md's diagnosis); this ends the episode there
instead of at the time limit. Off by default.

The compiled path is noise-free and deterministic; the Env adds configured noise around it with
its seeded generator (a compiled caller adds its own noise to the actions if it wants any).

Car model
---------
A dynamic bicycle model (one front, one rear axle) integrated ``car[CAR_SUBSTEPS]`` times per
tick with semi-implicit Euler: Pacejka lateral tyre forces per axle, a friction circle per axle
(drive and brake forces use up lateral grip: a locked or spinning axle slides), longitudinal
load transfer, rear-wheel drive limited by power and a low-speed force cap, engine braking,
brakes split front/rear, aerodynamic drag and rolling resistance, a steering-rate limit (TORCS's
360 deg/s), lower grip and higher rolling resistance off the asphalt. Below
``car[CAR_BLEND_SPEED]`` the lateral state blends into the kinematic bicycle model so a car can
start from rest. The car has no reverse gear.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.simulators.common import (  # noqa: F401  (status codes and feature names)
    BASE_FEATURE_NAMES,
    DEFAULT_LOOKAHEAD_M,
    FEATURE_NAMES,
    FINISHED,
    OFF_TRACK,
    RUNNING,
    STATUS_NAMES,
    TIMEOUT,
    feature_names,
    lookahead_feature_name,
)
from macrolab.simulators.track_driving.car import (
    CAR_BLEND_SPEED,
    CAR_BRAKE_FRONT_SHARE,
    CAR_CG_HEIGHT,
    CAR_CG_TO_FRONT,
    CAR_CG_TO_REAR,
    CAR_DRAG,
    CAR_ENGINE_BRAKE_FORCE,
    CAR_MASS,
    CAR_MAX_BRAKE_FORCE,
    CAR_MAX_DRIVE_FORCE,
    CAR_MU,
    CAR_OFF_TRACK_GRIP,
    CAR_OFF_TRACK_ROLLING,
    CAR_POWER,
    CAR_REAR_GRIP_RATIO,
    CAR_ROLLING,
    CAR_STEER_LOCK,
    CAR_STEER_RATE,
    CAR_SUBSTEPS,
    CAR_TYRE_B,
    CAR_TYRE_C,
    CAR_TYRE_E,
    CAR_YAW_INERTIA,
)
from macrolab.tracks import kernels
from macrolab.tracks.geometry import Track
from macrolab.units import GRAVITY_MPS2, TICK_S

announce()  # one line on stderr if this process compiles a kernel


# -- state layout ---------------------------------------------------------------------------
S_X = 0  # world position of the centre of gravity (m)
S_Y = 1
S_HEADING = 2  # yaw (rad, anticlockwise from +x, unwrapped)
S_VX = 3  # body-frame forward velocity (m/s)
S_VY = 4  # body-frame leftward velocity (m/s)
S_YAW_RATE = 5  # rad/s, positive anticlockwise
S_WHEEL_ANGLE = 6  # front-wheel angle (rad, positive left)
S_LONG_ACCEL = 7  # last longitudinal acceleration (m/s^2), for load transfer
S_SEGMENT = 8  # index of the track piece the car is on (projection hint)
S_TRACK_S = 9  # distance along the track (m, in [0, length))
S_LATERAL = 10  # lateral offset from the centreline (m, positive left)
S_PROGRESS = 11  # metres driven along the track since the section start (signed)
S_TIME = 12  # seconds since reset
S_TICKS = 13  # ticks since reset
S_LAPS_DONE = 14
S_LAP_START_TIME = 15
S_LAST_LAP_TIME = 16  # time of the last completed lap (s), -1 before the first
S_OFF_TRACK_EVENTS = 17
S_IS_OFF_TRACK = 18  # 1.0 while beyond the off-track limit
S_FINISH_TIME = 19  # section time (s) once finished, -1 before
S_STATUS = 20
S_SLOW_S = 21  # seconds in a row below the stall speed (counted only when a stall is set)
S_STALLED = 22  # 1.0 once the episode ended in a stall
N_STATE = 23

# -- course layout ----------------------------------------------------------------------------
C_START_S = 0
C_SECTION_LENGTH = 1
C_LAP_LENGTH = 2
C_OFF_TRACK_LIMIT = 3
C_TERMINATE_OFF_TRACK = 4
C_MAX_TIME = 5
C_TICK_S = 6
C_N_LOOKAHEAD = 7
C_STALL_S = 8  # seconds below C_STALL_SPEED that end the episode; 0: no stall ending
C_STALL_SPEED = 9  # m/s
N_COURSE_BASE = 10

#: Below this speed (m/s) the car counts as standing still, for a stall (``C_STALL_SPEED``).
DEFAULT_STALL_SPEED_MPS = 0.5

# -- observation layout (then one curvature_ahead per lookahead distance) -------------------
F_PROGRESS_M = 0
F_PROGRESS_FRAC = 1
F_LATERAL_M = 2
F_LATERAL_FRAC = 3
F_HEADING_ERROR = 4
F_SPEED = 5
F_LATERAL_SPEED = 6
F_YAW_RATE = 7
F_WHEEL_ANGLE = 8
F_CURVATURE = 9
N_BASE_FEATURES = 10

# The feature names (BASE_FEATURE_NAMES in F_* order, feature_names(), ...) are the interface
# every simulator shares: they live in macrolab.simulators.common and are imported above.


def make_course(
    track: Track,
    *,
    start_m: float = 0.0,
    section_length_m: float | None = None,
    off_track_margin_m: float = 0.0,
    terminate_off_track: bool = True,
    max_time_s: float = 300.0,
    lookahead_m: tuple[float, ...] = DEFAULT_LOOKAHEAD_M,
    stall_s: float | None = None,
    stall_speed_mps: float = DEFAULT_STALL_SPEED_MPS,
) -> np.ndarray:
    """The float64 course array for an episode from ``start_m`` over ``section_length_m``
    (``None``: one lap); ``stall_s`` ``None`` has no stall ending."""
    length = track.length_m if section_length_m is None else float(section_length_m)
    course = np.zeros(N_COURSE_BASE + len(lookahead_m))
    course[C_START_S] = float(start_m)
    course[C_SECTION_LENGTH] = length
    course[C_LAP_LENGTH] = track.length_m
    course[C_OFF_TRACK_LIMIT] = track.half_width_m + float(off_track_margin_m)
    course[C_TERMINATE_OFF_TRACK] = 1.0 if terminate_off_track else 0.0
    course[C_MAX_TIME] = float(max_time_s)
    course[C_TICK_S] = TICK_S
    course[C_N_LOOKAHEAD] = len(lookahead_m)
    course[C_STALL_S] = 0.0 if stall_s is None else float(stall_s)
    course[C_STALL_SPEED] = float(stall_speed_mps)
    course[N_COURSE_BASE:] = np.asarray(lookahead_m, dtype=np.float64)
    return course


def new_state() -> np.ndarray:
    """An empty state array (fill it with :func:`reset`)."""
    return np.zeros(N_STATE)


@njit(cache=True)
def reset(
    state: np.ndarray,
    segments: np.ndarray,
    info: np.ndarray,
    course: np.ndarray,
    lateral_m: float,
    speed_mps: float,
    heading_offset_rad: float,
    progress_m: float,
) -> None:
    """Place the car ``progress_m`` along the section (0: its start), aligned with the track
    plus ``heading_offset_rad``, and clear the clocks (see the module docstring)."""
    start = course[C_START_S] + progress_m
    x, y, heading = kernels.pose_at(segments, info, start, lateral_m)
    state[:] = 0.0
    state[S_X] = x
    state[S_Y] = y
    state[S_HEADING] = heading + heading_offset_rad
    state[S_VX] = max(speed_mps, 0.0)
    s, lateral, seg = kernels.project(segments, info, x, y, -1)
    # the start line itself belongs to the piece starting there, not the one ending there
    seg = kernels.segment_index(segments, info, start)
    state[S_SEGMENT] = seg
    state[S_TRACK_S] = kernels.wrap_distance(info, start)
    state[S_PROGRESS] = progress_m
    state[S_LATERAL] = lateral
    state[S_LAST_LAP_TIME] = -1.0
    state[S_FINISH_TIME] = -1.0
    state[S_STATUS] = RUNNING
    if abs(lateral) > course[C_OFF_TRACK_LIMIT]:
        state[S_IS_OFF_TRACK] = 1.0


@njit(cache=True)
def _tyre_force(slip: float, capacity: float, b: float, c: float, e: float) -> float:
    """Pacejka lateral force for slip angle ``slip``, peak ``capacity`` (opposes the slip)."""
    bx = b * slip
    return -capacity * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@njit(cache=True)
def _friction_circle(fx: float, fy: float, grip: float) -> tuple:
    """Scale the tyre force ``(fx, fy)`` back onto the circle of radius ``grip`` if outside."""
    demand_squared = fx * fx + fy * fy
    if demand_squared <= grip * grip or demand_squared == 0.0:
        return fx, fy
    scale = grip / math.sqrt(demand_squared)
    return fx * scale, fy * scale


@njit(cache=True)
def _integrate(
    state: np.ndarray, steer: float, accel: float, brake: float, car: np.ndarray, on_grass: bool
) -> None:
    """Advance the car's dynamics by one tick (``car[CAR_SUBSTEPS]`` Euler substeps)."""
    substeps = int(car[CAR_SUBSTEPS])
    dt = TICK_S / substeps
    mass = car[CAR_MASS]
    inertia = car[CAR_YAW_INERTIA]
    lf = car[CAR_CG_TO_FRONT]
    lr = car[CAR_CG_TO_REAR]
    wheelbase = lf + lr
    height = car[CAR_CG_HEIGHT]
    mu = car[CAR_MU]
    rolling = car[CAR_ROLLING] * mass * GRAVITY_MPS2
    if on_grass:
        mu *= car[CAR_OFF_TRACK_GRIP]
        rolling *= car[CAR_OFF_TRACK_ROLLING]
    b = car[CAR_TYRE_B]
    c = car[CAR_TYRE_C]
    e = car[CAR_TYRE_E]
    drag = car[CAR_DRAG]
    blend_speed = car[CAR_BLEND_SPEED]
    target_angle = steer * car[CAR_STEER_LOCK]
    max_turn = car[CAR_STEER_RATE] * dt

    x = state[S_X]
    y = state[S_Y]
    heading = state[S_HEADING]
    vx = state[S_VX]
    vy = state[S_VY]
    yaw_rate = state[S_YAW_RATE]
    delta = state[S_WHEEL_ANGLE]
    long_accel = state[S_LONG_ACCEL]

    cos_d = math.cos(delta)
    sin_d = math.sin(delta)
    for _ in range(substeps):
        if delta != target_angle:
            delta += min(max(target_angle - delta, -max_turn), max_turn)
            cos_d = math.cos(delta)
            sin_d = math.sin(delta)
        # axle loads with longitudinal load transfer
        transfer = mass * long_accel * height / wheelbase
        load_front = max(mass * GRAVITY_MPS2 * lr / wheelbase - transfer, 0.0)
        load_rear = max(mass * GRAVITY_MPS2 * lf / wheelbase + transfer, 0.0)
        grip_front = mu * load_front
        grip_rear = mu * car[CAR_REAR_GRIP_RATIO] * load_rear
        # longitudinal tyre forces; resisting ones act only while rolling forward (no reverse)
        moving = 1.0 if vx > 0.0 else 0.0
        drive = accel * min(car[CAR_MAX_DRIVE_FORCE], car[CAR_POWER] / max(vx, 1.0))
        drive -= (1.0 - accel) * car[CAR_ENGINE_BRAKE_FORCE] * moving
        braking = brake * car[CAR_MAX_BRAKE_FORCE] * moving
        fx_front = -braking * car[CAR_BRAKE_FRONT_SHARE]
        fx_rear = drive - braking * (1.0 - car[CAR_BRAKE_FRONT_SHARE])
        # lateral forces from the slip angles, then each axle's friction circle: a demand
        # beyond the grip (locking, wheelspin, too much slip) is scaled back onto the circle
        speed_x = max(vx, 1.0)
        slip_front = math.atan((vy + lf * yaw_rate) / speed_x) - delta
        slip_rear = math.atan((vy - lr * yaw_rate) / speed_x)
        fy_front = _tyre_force(slip_front, grip_front, b, c, e)
        fy_rear = _tyre_force(slip_rear, grip_rear, b, c, e)
        fx_front, fy_front = _friction_circle(fx_front, fy_front, grip_front)
        fx_rear, fy_rear = _friction_circle(fx_rear, fy_rear, grip_rear)
        # body-frame equations of motion
        speed = math.sqrt(vx * vx + vy * vy)
        force_x = fx_rear + fx_front * cos_d - fy_front * sin_d - drag * speed * vx
        force_x -= rolling * moving
        force_y = fy_rear + fx_front * sin_d + fy_front * cos_d - drag * speed * vy
        moment = lf * (fy_front * cos_d + fx_front * sin_d) - lr * fy_rear
        long_accel = force_x / mass
        vx += (long_accel + vy * yaw_rate) * dt
        vy += (force_y / mass - vx * yaw_rate) * dt
        yaw_rate += moment / inertia * dt
        if vx < 0.0:  # no reverse gear: the car stops rather than rolling back
            vx = 0.0
        speed_squared = vx * vx + vy * vy
        if speed_squared < blend_speed * blend_speed:  # blend into the kinematic bicycle
            weight = math.sqrt(speed_squared) / blend_speed
            kinematic_yaw = vx * math.tan(delta) / wheelbase
            yaw_rate = weight * yaw_rate + (1.0 - weight) * kinematic_yaw
            vy = weight * vy + (1.0 - weight) * kinematic_yaw * lr
        cos_h = math.cos(heading)
        sin_h = math.sin(heading)
        x += (vx * cos_h - vy * sin_h) * dt
        y += (vx * sin_h + vy * cos_h) * dt
        heading += yaw_rate * dt

    state[S_X] = x
    state[S_Y] = y
    state[S_HEADING] = heading
    state[S_VX] = vx
    state[S_VY] = vy
    state[S_YAW_RATE] = yaw_rate
    state[S_WHEEL_ANGLE] = delta
    state[S_LONG_ACCEL] = long_accel


@njit(cache=True)
def step_tick(
    state: np.ndarray,
    steer: float,
    accel: float,
    brake: float,
    segments: np.ndarray,
    info: np.ndarray,
    car: np.ndarray,
    course: np.ndarray,
) -> int:
    """Advance one tick holding ``[steer, accel, brake]``; return the status code."""
    steer = min(max(steer, -1.0), 1.0)
    accel = min(max(accel, 0.0), 1.0)
    brake = min(max(brake, 0.0), 1.0)
    on_grass = abs(state[S_LATERAL]) > info[kernels.INFO_HALF_WIDTH]
    _integrate(state, steer, accel, brake, car, on_grass)

    tick = course[C_TICK_S]
    previous_time = state[S_TIME]
    previous_progress = state[S_PROGRESS]
    s, lateral, seg = kernels.project(segments, info, state[S_X], state[S_Y], int(state[S_SEGMENT]))
    moved = s - state[S_TRACK_S]
    length = info[kernels.INFO_LENGTH]
    if info[kernels.INFO_CLOSED] > 0.5:
        moved -= length * math.floor(moved / length + 0.5)
    state[S_TRACK_S] = s
    state[S_LATERAL] = lateral
    state[S_SEGMENT] = seg
    state[S_PROGRESS] = previous_progress + moved
    state[S_TICKS] += 1.0
    state[S_TIME] = state[S_TICKS] * tick
    progress = state[S_PROGRESS]

    lap_length = course[C_LAP_LENGTH]
    next_lap = (state[S_LAPS_DONE] + 1.0) * lap_length
    if progress >= next_lap and previous_progress < next_lap:
        crossed = _crossing_time(previous_time, tick, previous_progress, progress, next_lap)
        state[S_LAST_LAP_TIME] = crossed - state[S_LAP_START_TIME]
        state[S_LAP_START_TIME] = crossed
        state[S_LAPS_DONE] += 1.0

    off = abs(lateral) > course[C_OFF_TRACK_LIMIT]
    stalled = False
    if course[C_STALL_S] > 0.0:
        if speed_of(state) < course[C_STALL_SPEED]:
            state[S_SLOW_S] += tick
        else:
            state[S_SLOW_S] = 0.0
        stalled = state[S_SLOW_S] >= course[C_STALL_S] - 1e-9
        if stalled:
            state[S_STALLED] = 1.0
            off = True  # ends the episode as leaving the track does (module docstring)
    if off and state[S_IS_OFF_TRACK] < 0.5:
        state[S_OFF_TRACK_EVENTS] += 1.0
    state[S_IS_OFF_TRACK] = 1.0 if off else 0.0

    status = RUNNING
    section = course[C_SECTION_LENGTH]
    if progress >= section and previous_progress < section:
        state[S_FINISH_TIME] = _crossing_time(
            previous_time, tick, previous_progress, progress, section
        )
        status = FINISHED
    elif off and (course[C_TERMINATE_OFF_TRACK] > 0.5 or stalled):
        status = OFF_TRACK
    elif state[S_TIME] >= course[C_MAX_TIME] - 1e-9:
        status = TIMEOUT
    state[S_STATUS] = status
    return status


@njit(cache=True)
def _crossing_time(
    previous_time: float, tick: float, before: float, after: float, target: float
) -> float:
    """When ``target`` metres were passed, interpolated linearly inside the tick."""
    gained = after - before
    fraction = 1.0 if gained <= 0.0 else (target - before) / gained
    return previous_time + tick * min(max(fraction, 0.0), 1.0)


@njit(cache=True)
def hold(
    state: np.ndarray,
    steer: float,
    accel: float,
    brake: float,
    n_ticks: int,
    segments: np.ndarray,
    info: np.ndarray,
    car: np.ndarray,
    course: np.ndarray,
) -> tuple:
    """Hold one movement for up to ``n_ticks`` ticks: ``(status, ticks_run)``."""
    status = RUNNING
    ran = 0
    for _ in range(n_ticks):
        status = step_tick(state, steer, accel, brake, segments, info, car, course)
        ran += 1
        if status != RUNNING:
            break
    return status, ran


@njit(cache=True)
def observe(
    state: np.ndarray, segments: np.ndarray, info: np.ndarray, course: np.ndarray, out: np.ndarray
) -> None:
    """Write the features (order: :func:`feature_names`) into ``out``."""
    s = state[S_TRACK_S]
    vx = state[S_VX]
    vy = state[S_VY]
    out[F_PROGRESS_M] = state[S_PROGRESS]
    out[F_PROGRESS_FRAC] = state[S_PROGRESS] / course[C_SECTION_LENGTH]
    out[F_LATERAL_M] = state[S_LATERAL]
    out[F_LATERAL_FRAC] = state[S_LATERAL] / info[kernels.INFO_HALF_WIDTH]
    seg = int(state[S_SEGMENT])
    k = segments[seg, kernels.SEG_CURVATURE]
    track_heading = segments[seg, kernels.SEG_HEADING] + k * (s - segments[seg, kernels.SEG_START])
    out[F_HEADING_ERROR] = kernels.wrap_angle(state[S_HEADING] - track_heading)
    out[F_SPEED] = math.sqrt(vx * vx + vy * vy)
    out[F_LATERAL_SPEED] = vy
    out[F_YAW_RATE] = state[S_YAW_RATE]
    out[F_WHEEL_ANGLE] = state[S_WHEEL_ANGLE]
    out[F_CURVATURE] = k
    # walk forward from the car's piece to each lookahead point (distances are increasing)
    n = segments.shape[0]
    closed = info[kernels.INFO_CLOSED] > 0.5
    piece = seg
    skipped = 0.0  # length of the pieces walked past, from the start of the car's piece
    base = s - segments[seg, kernels.SEG_START]
    for j in range(int(course[C_N_LOOKAHEAD])):
        offset = base + course[N_COURSE_BASE + j]
        while offset - skipped >= segments[piece, kernels.SEG_LENGTH]:
            if piece == n - 1 and not closed:
                break
            skipped += segments[piece, kernels.SEG_LENGTH]
            piece = piece + 1 if piece < n - 1 else 0
        out[N_BASE_FEATURES + j] = segments[piece, kernels.SEG_CURVATURE]


@njit(cache=True)
def speed_of(state: np.ndarray) -> float:
    """Ground speed (m/s)."""
    return math.sqrt(state[S_VX] ** 2 + state[S_VY] ** 2)
