"""``simulator=pymunk``: a rigid-body car in pymunk on a macrolab track whose edges are walls.

The car is one pymunk body (a box chassis) pushed by tyre forces computed per axle every physics
sub-step, a dynamic bicycle model on a rigid body:

* lateral force per axle from its slip angle, linear with cornering stiffness up to the grip
  limit;
* drive force ``accel * min(max_drive_force_n, power_w / speed)``, split front / rear by
  ``drive_front_share`` (0.5 by default: with all of it on the rear this tyre model spins the
  car whenever full throttle meets a bend near the limit); engine braking
  ``(1 - accel) * engine_brake_force_n`` with the pedal released;
* brake force ``brake * max_brake_force_n`` split by ``brake_front_share``; brakes, engine
  braking and rolling resistance together never more than stop the car (no reverse gear);
* a friction circle per axle: an axle's combined longitudinal and lateral force is scaled down
  to ``mu * axle load`` (times ``rear_grip_ratio`` at the rear), with longitudinal load
  transfer (``cg_height_m``), so braking in a bend costs cornering grip and a bend taken too
  fast slides the car wide;
* aerodynamic drag ``0.5 * rho * CdA * v^2``, rolling resistance ``c_rr * m * g``;
* a steering-rate limit (TORCS: 360 deg/s).

The track's left and right edges (``wall_offset_m`` outside them) are static pymunk segment
walls, so the car cannot leave the track: touching a wall is the failure. pymunk solves the
contact (elastic, frictional), so a hit costs speed; it is reported as ``info["off_track"]``
on the tick the contact begins (``off_track_events`` counts them) and ends the episode unless
``terminate_off_track`` is false.

The interface is the built-in simulator's (:mod:`macrolab.simulators.track_driving`): the same
config keys where the quantity is the same (``track``, ``section``, ``start_m`` ..., the car
under ``car:`` with the same parameter names), the same feature names and ``info`` keys. One
``step()`` holds ``[steer, accel, brake]`` for one 20 ms tick of ``car.substeps`` pymunk
steps. pymunk's solver is deterministic for the same sequence of calls; the walls are built
once and every ``reset()`` replaces the car body (removing it drops its contacts), so an episode
does not depend on the ones before it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import pymunk

from macrolab.errors import ConfigError
from macrolab.registry import register
from macrolab.simulators import common
from macrolab.simulators.base import DrivingEnv, with_noise
from macrolab.simulators.track_driving.car import CarParameters
from macrolab.tracks import Track, kernels
from macrolab.units import GRAVITY_MPS2, TICK_S

CAR_COLLISION_TYPE = 1
WALL_COLLISION_TYPE = 2
#: Below this wheel speed (m/s) the slip angle uses this speed, so a car at rest stays defined.
LOW_SPEED_MPS = 1.0
#: Wall segments: chord length along the edge (m; 5 mm sagitta on an R100) and thickness.
WALL_STEP_M = 2.0
WALL_RADIUS_M = 0.1
#: The built-in simulator's car: the defaults the pymunk car shares with it (one source).
_BUILT_IN_CAR = CarParameters()
#: Car parameters that may be 0 (the others must be > 0).
MAY_BE_ZERO = (
    "cg_height_m",
    "engine_brake_force_n",
    "rolling_coefficient",
    "drag_area_m2",
    "drive_front_share",
    "brake_front_share",
)


@dataclass(frozen=True)
class PymunkCarParameters:
    """The pymunk car's physical parameters (SI units).

    Names and defaults follow (and, where the quantity is the same, are) the built-in simulator's
    :class:`~macrolab.simulators.track_driving.car.CarParameters` (a TORCS car1-trb1-like car)
    where the quantity is the same; the tyre is linear up to the friction circle instead of
    Pacejka, so it has cornering stiffnesses, and the drive is split between the axles.

    Attributes:
        mass_kg: total mass.
        yaw_inertia_kgm2: moment of inertia about the vertical axis.
        cg_to_front_m, cg_to_rear_m: centre of mass to the front and rear axle.
        cg_height_m: height of the centre of mass: accelerating moves load (and grip) to the
            rear axle, braking to the front (0: no load transfer).
        length_m, width_m: the chassis box (what hits the walls).
        mu: tyre-road friction: an axle's friction circle has radius ``mu * axle load``.
        rear_grip_ratio: rear grip relative to the front; above 1 the front gives up first, so
            a car over the limit runs wide rather than spinning.
        cornering_stiffness_front_npr, cornering_stiffness_rear_npr: lateral force per radian
            of slip angle, per axle.
        power_w: engine power at the wheels (drive force = power / speed).
        max_drive_force_n: drive force cap at low speed.
        drive_front_share: fraction of the drive force on the front axle (0 = rear drive).
        engine_brake_force_n: retarding force with the accelerator released.
        max_brake_force_n: total brake force at full pedal.
        brake_front_share: fraction of the brake force on the front axle.
        air_density_kgpm3, drag_area_m2: aerodynamic drag ``0.5 rho CdA v^2``.
        rolling_coefficient: rolling resistance per unit weight.
        steer_lock_rad: front-wheel angle at full steer (TORCS ``steerLock``).
        steer_rate_radps: how fast the wheels turn towards the commanded angle.
        substeps: pymunk steps per 20 ms tick.
    """

    mass_kg: float = _BUILT_IN_CAR.mass_kg
    yaw_inertia_kgm2: float = _BUILT_IN_CAR.yaw_inertia_kgm2
    cg_to_front_m: float = _BUILT_IN_CAR.cg_to_front_m
    cg_to_rear_m: float = _BUILT_IN_CAR.cg_to_rear_m
    cg_height_m: float = _BUILT_IN_CAR.cg_height_m
    length_m: float = 4.6
    width_m: float = 1.95
    mu: float = _BUILT_IN_CAR.mu
    rear_grip_ratio: float = _BUILT_IN_CAR.rear_grip_ratio
    cornering_stiffness_front_npr: float = 80_000.0
    cornering_stiffness_rear_npr: float = 90_000.0
    power_w: float = _BUILT_IN_CAR.power_w
    max_drive_force_n: float = _BUILT_IN_CAR.max_drive_force_n
    drive_front_share: float = 0.5
    engine_brake_force_n: float = _BUILT_IN_CAR.engine_brake_force_n
    max_brake_force_n: float = _BUILT_IN_CAR.max_brake_force_n
    brake_front_share: float = _BUILT_IN_CAR.brake_front_share
    air_density_kgpm3: float = _BUILT_IN_CAR.air_density_kgpm3
    drag_area_m2: float = _BUILT_IN_CAR.drag_area_m2
    rolling_coefficient: float = _BUILT_IN_CAR.rolling_coefficient
    steer_lock_rad: float = _BUILT_IN_CAR.steer_lock_rad
    steer_rate_radps: float = _BUILT_IN_CAR.steer_rate_radps
    substeps: int = 4

    def __post_init__(self) -> None:
        common.check_car_numbers(self, MAY_BE_ZERO)
        for name in ("drive_front_share", "brake_front_share"):
            if getattr(self, name) > 1:
                raise ConfigError(
                    f"simulator.car.{name} must be in [0, 1], got {getattr(self, name)}"
                )

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> PymunkCarParameters:
        """Build from a config node, naming any unknown key and the accepted ones."""
        return common.parameters_from_config(cls, config)

    @property
    def wheelbase_m(self) -> float:
        """Front-to-rear axle distance."""
        return self.cg_to_front_m + self.cg_to_rear_m

    def axle_loads_n(self, long_accel_mps2: float = 0.0) -> tuple[float, float]:
        """(front, rear) axle loads, with the load transfer of a longitudinal acceleration."""
        weight = self.mass_kg * GRAVITY_MPS2
        transfer = self.mass_kg * long_accel_mps2 * self.cg_height_m / self.wheelbase_m
        return (
            max(weight * self.cg_to_rear_m / self.wheelbase_m - transfer, 0.0),
            max(weight * self.cg_to_front_m / self.wheelbase_m + transfer, 0.0),
        )

    def as_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)


#: The car of the signature's default (its fields are the ``simulator.car`` defaults).
DEFAULT_CAR = PymunkCarParameters()


class PymunkCarEnv(DrivingEnv):
    """A pymunk rigid-body car on a track with walls, driven by ``[steer, accel, brake]``.

    Observation: the built-in simulator's named features
    (:func:`~macrolab.simulators.track_driving.compiled.feature_names`). Reward: metres gained
    along the track in the tick. An episode ends when the section is driven (``terminated``,
    ``info["finished"]``), when the car touches a wall if ``terminate_off_track``
    (``terminated``, ``info["off_track"]``), or after ``max_time_s`` (``truncated``).

    Args:
        track: a built-in track name (``conf/tracks/<name>.yaml``) or a path to a track YAML or
            TORCS XML file.
        section: a named section of the track (its ``sections:``); overrides start_m / end_m.
        start_m: where the episode starts, metres along the track from the start line.
        end_m: where it ends; ``None`` drives ``laps`` whole laps from ``start_m``. On a closed
            track an ``end_m`` below ``start_m`` runs through the start line.
        laps: whole laps to drive when ``end_m`` is ``None``.
        start_speed_mps: speed at the start, aligned with the track.
        start_lateral_m: lateral offset at the start (positive left).
        terminate_off_track: end the episode when the car touches a wall (else drive on).
        max_time_s: truncate after this long; ``None``: 30 s + 1 s per 5 m of section.
        lookahead_m: distances ahead for the ``curvature_ahead_<d>m_1pm`` features.
        car: car parameters (:class:`PymunkCarParameters`).
        wall_offset_m: the walls stand this far outside the track edges.
        wall_elasticity, wall_friction: contact properties of the walls (pymunk multiplies
            them with the chassis', which are 1).
        render_mode: ``"rgb_array"`` or ``"human"``.
        render_size_px: side of the square rendering.

    The registered factory (:data:`make_env`) also takes ``action_noise_std``,
    ``observation_noise_std`` and ``start_noise_std`` (:mod:`macrolab.simulators.noise`).
    """

    #: Heading error and wheel angle are wrapped and limited, the speed is >= 0, the rest is
    #: unbounded: the features never leave the bounds, so they are not clipped.
    clip_observation = False

    def __init__(
        self,
        track: str | Track = "e_track_5",
        section: str | None = None,
        start_m: float = 0.0,
        end_m: float | None = None,
        laps: int = 1,
        start_speed_mps: float = 0.0,
        start_lateral_m: float = 0.0,
        terminate_off_track: bool = True,
        max_time_s: float | None = None,
        lookahead_m: Sequence[float] = common.DEFAULT_LOOKAHEAD_M,
        car: PymunkCarParameters | Mapping[str, Any] | None = DEFAULT_CAR,
        wall_offset_m: float = 0.0,
        wall_elasticity: float = 0.3,
        wall_friction: float = 0.5,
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
        self.car = PymunkCarParameters.from_config(car)
        self._set_walls(wall_offset_m, wall_elasticity, wall_friction)
        self.render_size_px = int(render_size_px)

        c = self.car
        self.substep_s = TICK_S / int(c.substeps)
        front_load, rear_load = c.axle_loads_n()
        self.axle_mass_kg = (front_load / GRAVITY_MPS2, rear_load / GRAVITY_MPS2)
        self.drag_factor = 0.5 * c.air_density_kgpm3 * c.drag_area_m2
        self.rolling_force_n = c.rolling_coefficient * c.mass_kg * GRAVITY_MPS2

        self._segments, self._track_info = self.track.arrays()
        self._walls = self.track.edges(step_m=WALL_STEP_M, margin_m=self.wall_offset_m)
        self._set_observation_bounds(
            *common.feature_bounds(
                self.feature_names,
                max_curvature_1pm=common.curvature_bound(self.track.min_radius_m),
                wheel_lock_rad=self.car.steer_lock_rad,
            )
        )
        self._build_walls()
        self._start(0.0, 0.0, 0.0)

    def _set_walls(self, offset_m: float, elasticity: float, friction: float) -> None:
        """Check and keep the walls' settings (the start must be inside the walls)."""
        if not abs(self.start_lateral_m) < self.track.half_width_m + offset_m:
            raise ConfigError(
                f"simulator.start_lateral_m must be inside the walls "
                f"(|lateral| < {self.track.half_width_m + offset_m} m), "
                f"got {self.start_lateral_m!r}"
            )
        for key, value in (
            ("wall_offset_m", offset_m),
            ("wall_elasticity", elasticity),
            ("wall_friction", friction),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
                raise ConfigError(f"simulator.{key} must be a number >= 0, got {value!r}")
        self.wall_offset_m = float(offset_m)
        self.wall_elasticity = float(elasticity)
        self.wall_friction = float(friction)

    # -- the simulator's own part of the skeleton ----------------------------------------

    def _tick(self, steer: float, accel: float, brake: float) -> tuple[float, int]:
        self._wall_hit = False
        for _ in range(int(self.car.substeps)):
            self._apply_tyre_forces(steer, accel, brake)
            self.space.step(self.substep_s)
        self._ticks += 1

        before = self._progress_m
        self._update_progress()
        return self._end_tick(before, failed=self._wall_hit and self.terminate_off_track)

    def _pose(self) -> tuple[float, float, float]:
        x, y = self.body.position
        return float(x), float(y), float(self.body.angle)

    def _caption(self) -> str:
        speed = math.hypot(*self.body.velocity)
        return (
            f"{self.track.name} (pymunk)  t={self._ticks * TICK_S:6.2f} s  "
            f"v={speed * 3.6:5.1f} km/h  {self._progress_m:7.1f}/{self.section_length_m:.0f} m"
        )

    def _window(self) -> dict[str, str]:
        return {"window_title": "macrolab pymunk car"}

    # -- physics -------------------------------------------------------------------------

    def _build_walls(self) -> None:
        """The pymunk space with the track's walls, built once: they never move."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)  # seen from above: the tyre forces do the work
        space.iterations = 10
        walls = []
        for polyline in self._walls:
            for a, b in zip(polyline[:-1], polyline[1:], strict=True):
                wall = pymunk.Segment(space.static_body, tuple(a), tuple(b), WALL_RADIUS_M)
                wall.elasticity = self.wall_elasticity
                wall.friction = self.wall_friction
                wall.collision_type = WALL_COLLISION_TYPE
                walls.append(wall)
        space.add(*walls)
        space.on_collision(CAR_COLLISION_TYPE, WALL_COLLISION_TYPE, begin=self._on_wall_contact)
        self.space = space
        self.body: pymunk.Body | None = None

    def _start(self, lateral_m: float, speed_mps: float, heading_rad: float) -> None:
        """A new car body at the section start (the old one and its contacts removed)."""
        c = self.car
        if self.body is not None:
            self.space.remove(self.body, self._chassis)
        body = pymunk.Body(c.mass_kg, c.yaw_inertia_kgm2)
        # The body's origin is the centre of mass; the box is centred between the bumpers,
        # which sit symmetrically around the axles.
        middle = 0.5 * (c.cg_to_front_m - c.cg_to_rear_m)
        half_l, half_w = 0.5 * c.length_m, 0.5 * c.width_m
        corners = [(middle + half_l, half_w), (middle - half_l, half_w)]
        corners += [(middle - half_l, -half_w), (middle + half_l, -half_w)]
        chassis = pymunk.Poly(body, corners, radius=0.05)
        chassis.elasticity = 1.0
        chassis.friction = 1.0
        chassis.collision_type = CAR_COLLISION_TYPE
        x, y, track_heading = self.track.pose_at(self.start_m, self.start_lateral_m + lateral_m)
        heading = track_heading + heading_rad
        speed = max(self.start_speed_mps + speed_mps, 0.0)
        body.position = (x, y)
        body.angle = heading
        body.velocity = (speed * math.cos(heading), speed * math.sin(heading))
        self.space.add(body, chassis)
        self.body, self._chassis = body, chassis

        s, lateral, self._segment = kernels.project(self._segments, self._track_info, x, y, -1)
        self._track_s = float(s)
        self._lateral = float(lateral)
        self._progress_m = 0.0
        self._ticks = 0
        self._lap_times: list[float] = []
        self._lap_start_s = 0.0
        self._section_time_s: float | None = None
        self._status = 0
        self._wall_hit = False
        self._wall_contacts = 0
        self._wheel_angle = 0.0
        self._long_accel = 0.0

    def _on_wall_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        """pymunk ``begin`` callback: the car started touching a wall (pymunk solves it)."""
        self._wall_hit = True
        self._wall_contacts += 1

    def _apply_tyre_forces(self, steer: float, accel: float, brake: float) -> None:
        """Set the chassis force and torque for one sub-step from the per-axle tyre model."""
        c, body, dt = self.car, self.body, self.substep_s
        cos_h, sin_h = math.cos(body.angle), math.sin(body.angle)
        vx_world, vy_world = body.velocity
        u = cos_h * vx_world + sin_h * vy_world  # forward speed, body frame
        v = -sin_h * vx_world + cos_h * vy_world  # leftward speed, body frame
        r = body.angular_velocity
        turn = c.steer_rate_radps * dt
        target = steer * c.steer_lock_rad
        delta = self._wheel_angle + max(-turn, min(turn, target - self._wheel_angle))
        self._wheel_angle = delta
        cos_d, sin_d = math.cos(delta), math.sin(delta)

        # Each axle's velocity; the front one in the wheels' frame (turned by delta).
        v_front = v + r * c.cg_to_front_m
        u_front_wheel = cos_d * u + sin_d * v_front
        v_front_wheel = -sin_d * u + cos_d * v_front
        v_rear = v - r * c.cg_to_rear_m

        speed = math.hypot(u, v)
        drive = accel * min(c.max_drive_force_n, c.power_w / max(speed, 1.0))
        # Brakes, engine braking and rolling resistance oppose the motion, together never more
        # than stops the car within this sub-step.
        brake_force = brake * c.max_brake_force_n
        engine_brake = (1.0 - accel) * c.engine_brake_force_n
        resisting = brake_force + engine_brake + self.rolling_force_n
        stop = c.mass_kg * abs(u) / dt
        share = min(1.0, stop / resisting) if resisting > 0.0 else 0.0
        direction = 1.0 if u > 0.0 else (-1.0 if u < 0.0 else 0.0)
        # Engine braking acts through the driven wheels, shared as the drive is.
        brake_front = (
            direction
            * share
            * (brake_force * c.brake_front_share + engine_brake * c.drive_front_share)
        )
        brake_rear = (
            direction
            * share
            * (
                brake_force * (1.0 - c.brake_front_share)
                + engine_brake * (1.0 - c.drive_front_share)
            )
        )
        fx_front = drive * c.drive_front_share - brake_front
        fx_rear = drive * (1.0 - c.drive_front_share) - brake_rear
        fy_front = self._lateral_force(0, u_front_wheel, v_front_wheel)
        fy_rear = self._lateral_force(1, u, v_rear)
        front_load, rear_load = c.axle_loads_n(self._long_accel)
        fx_front, fy_front = _friction_circle(fx_front, fy_front, c.mu * front_load)
        fx_rear, fy_rear = _friction_circle(fx_rear, fy_rear, c.mu * c.rear_grip_ratio * rear_load)

        # Wheel frame -> body frame, resistances, then body frame -> world frame.
        front_x = cos_d * fx_front - sin_d * fy_front
        front_y = sin_d * fx_front + cos_d * fy_front
        drag = self.drag_factor * speed
        fx = front_x + fx_rear - drag * u - direction * share * self.rolling_force_n
        fy = front_y + fy_rear - drag * v
        self._long_accel = fx / c.mass_kg  # the load transfer of the next sub-step
        body.force = (cos_h * fx - sin_h * fy, sin_h * fx + cos_h * fy)
        body.torque = c.cg_to_front_m * front_y - c.cg_to_rear_m * fy_rear

    def _lateral_force(self, axle: int, u: float, v: float) -> float:
        """Linear tyre, never more than stops the axle's sideways slide in one sub-step."""
        stiffness = (
            self.car.cornering_stiffness_front_npr
            if axle == 0
            else self.car.cornering_stiffness_rear_npr
        )
        force = -stiffness * math.atan2(v, max(abs(u), LOW_SPEED_MPS))
        stop = self.axle_mass_kg[axle] * abs(v) / self.substep_s
        return max(-stop, min(stop, force))

    # -- progress, timing, observation ---------------------------------------------------

    def _update_progress(self) -> None:
        """Follow the car along the track: progress grows by the signed distance moved."""
        x, y = self.body.position
        s, lateral, self._segment = kernels.project(
            self._segments, self._track_info, x, y, self._segment
        )
        self._lateral = float(lateral)
        delta = float(s) - self._track_s
        if self.track.closed:
            length = self.track.length_m
            delta = (delta + 0.5 * length) % length - 0.5 * length
        self._track_s = float(s)
        before = self._progress_m
        self._progress_m += delta
        self._lap_start_s = common.record_laps(
            self._lap_times,
            self._lap_start_s,
            laps=self.laps,
            lap_length_m=self.track.length_m,
            ticks=self._ticks,
            before_m=before,
            after_m=self._progress_m,
        )

    def _features(self) -> list[float]:
        body = self.body
        heading = float(body.angle)
        s, lateral = self._track_s, self._lateral
        track_heading = kernels.heading_at(self._segments, self._track_info, s)
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        vx, vy = body.velocity
        # read once per tick: _info (called right after, by the skeleton's _emit) uses them
        self._kinematics = (heading, vx, vy, cos_h * vx + sin_h * vy)
        values = [
            self._progress_m,
            self._progress_m / self.section_length_m,
            lateral,
            lateral / self.track.half_width_m,
            kernels.wrap_angle(heading - track_heading),
            math.hypot(vx, vy),
            -sin_h * vx + cos_h * vy,
            body.angular_velocity,
            self._wheel_angle,
            kernels.curvature_at(self._segments, self._track_info, s),
        ]
        return values + [
            kernels.curvature_at(self._segments, self._track_info, s + d) for d in self.lookahead_m
        ]

    def _info(self) -> dict[str, Any]:
        x, y = (float(p) for p in self.body.position)
        heading, vx, vy, forward_speed = self._kinematics
        info = common.driving_info(
            progress_m=self._progress_m,
            track_position_m=float(self._track_s),
            status=self._status,
            off_track=self._wall_hit,
            off_track_events=self._wall_contacts,
            section_time_s=self._section_time_s,
            lap_times_s=self._lap_times,
            time_s=self._ticks * TICK_S,
            x=x,
            y=y,
            heading_rad=float(math.remainder(heading, 2 * math.pi)),
            lateral_m=float(self._lateral),
            speed_mps=float(math.hypot(vx, vy)),
        )
        info["forward_speed_mps"] = float(forward_speed)
        return info


def _friction_circle(fx: float, fy: float, limit: float) -> tuple[float, float]:
    """Scale an axle's combined force down to its grip limit."""
    magnitude = math.hypot(fx, fy)
    if magnitude <= limit:
        return fx, fy
    scale = limit / magnitude
    return fx * scale, fy * scale


#: The registered factory of ``simulator=pymunk`` and ``macrolab/PymunkCar-v0``:
#: :class:`PymunkCarEnv`'s parameters plus the noise keys (:func:`~macrolab.simulators.base.with_noise`).
make_env = with_noise(PymunkCarEnv)

register("simulator", "pymunk")(make_env)
