"""A rigid-body car in pymunk on a macrolab track whose edges are walls.

The car is one pymunk body (a box chassis) moved by tyre forces computed per axle every physics
sub-step, in the spirit of a dynamic bicycle model on a rigid body:

* lateral force per axle from its slip angle, linear with cornering stiffness up to the
  grip limit;
* drive force ``accel * min(max_drive_force_n, engine_power_w / speed)``, split front / rear
  by ``drive_bias_front`` (0.5 by default: with all of it on the rear, full throttle in a bend
  at the limit spins the car, as it would);
* brake force ``brake * max_brake_force_n`` split front / rear by ``brake_bias_front``; with
  rolling resistance never more than stops the car this sub-step (no reverse gear);
* a friction circle per axle: the combined longitudinal + lateral force of an axle is scaled
  down to ``mu * axle load`` (times ``rear_grip_factor`` at the rear), so braking in a bend
  costs cornering grip and a bend taken too fast slides the car wide;
* aerodynamic drag ``0.5 * rho * CdA * v^2`` and rolling resistance ``c_rr * m * g``.

The track's left and right edges (``wall_offset_m`` outside them) are static pymunk segment
walls. The car cannot leave the track: hitting a wall is its failure event. The collision is
solved by pymunk (elastic and frictional contact), so a hit costs speed; it is reported as
``off_track`` in ``info`` and ends the episode unless ``terminate_off_track`` is false.

One ``step()`` holds ``[steer, accel, brake]`` for one 20 ms tick of ``substeps`` pymunk steps.
Pymunk's solver is deterministic for the same sequence of calls. The walls are built once;
every ``reset()`` replaces the car body (removing it drops its contacts), so an episode does
not depend on the ones before it (tested).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from macrolab.errors import ConfigError, MacrolabError
from macrolab.registry import register
from macrolab.tracks import Track, kernels, load_track
from macrolab.units import DRIVING_MOVEMENTS, TICK_MS, TICK_S

GRAVITY_MPS2 = 9.81
CAR_COLLISION_TYPE = 1
WALL_COLLISION_TYPE = 2
#: Below this wheel speed (m/s) the slip angle uses this speed, so a car at rest stays defined.
LOW_SPEED_MPS = 1.0


class PymunkCarEnv(gym.Env):
    """A pymunk rigid-body car on a track with walls, driven by ``[steer, accel, brake]``.

    Args:
        track: built-in track name (``conf/tracks/<name>.yaml``) or a path to a YAML / TORCS
            XML track file.
        section: a named section of the track (its ``start_m`` / ``end_m``); overrides them.
        start_m: where the section starts, metres along the centre line.
        end_m: where it ends; ``None`` runs ``laps`` whole laps from ``start_m``.
        laps: laps to drive when ``end_m`` is ``None``.
        start_speed_mps: speed at the start (on the centre line, aligned with the track).
        mass_kg, length_m, width_m: chassis mass and box size.
        yaw_inertia_kgm2: moment of inertia about the vertical axis.
        wheelbase_m: distance between the axles; ``cg_to_front_m`` places the centre of mass.
        mu: tyre-road friction coefficient (friction circle radius = mu * axle load).
        rear_grip_factor: the rear tyres' grip relative to the front's; above 1 the front
            gives up first, so a car over the limit pushes wide (understeer) rather than
            spinning, like a car set up for stability.
        cornering_stiffness_front_npr, cornering_stiffness_rear_npr: lateral force per radian of
            slip, per axle.
        max_steer_rad: front-wheel angle at full lock (TORCS ``steerLock``, 21 deg).
        steer_rate_radps: how fast the front wheels turn towards the commanded angle
            (TORCS: 360 deg/s).
        max_drive_force_n: drive force at full throttle at low speed.
        engine_power_w: above ``power / force`` m/s the drive force falls as ``power / speed``.
        max_brake_force_n: total brake force at full brake; ``brake_bias_front`` on the front.
        drive_bias_front: share of the drive force on the front axle (0 = rear-wheel drive).
        drag_area_m2: drag coefficient times frontal area (CdA); ``air_density_kgpm3`` rho.
        rolling_resistance: rolling-resistance coefficient.
        substeps: pymunk steps per 20 ms tick.
        wall_offset_m: walls this far outside the track edges.
        wall_elasticity, wall_friction: contact properties of walls (pymunk multiplies them with
            the car's, which are 1.0 and 1.0).
        terminate_off_track: end the episode when the car touches a wall (else only report).
        max_time_s: truncate an episode after this long.
        lookahead_m: distances ahead at which the curvature is observed.
        render_mode: ``"rgb_array"`` or ``"human"``.
        screen_size_px: side of the square rendering.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 1000 // TICK_MS}
    movement_names: tuple[str, ...] = DRIVING_MOVEMENTS
    tick_ms: int = TICK_MS

    def __init__(
        self,
        track: str = "e_track_5",
        section: str | None = None,
        start_m: float = 0.0,
        end_m: float | None = None,
        laps: int = 1,
        start_speed_mps: float = 0.0,
        mass_kg: float = 1150.0,
        yaw_inertia_kgm2: float = 1800.0,
        length_m: float = 4.6,
        width_m: float = 1.95,
        wheelbase_m: float = 2.6,
        cg_to_front_m: float = 1.25,
        mu: float = 1.2,
        rear_grip_factor: float = 1.1,
        cornering_stiffness_front_npr: float = 80_000.0,
        cornering_stiffness_rear_npr: float = 90_000.0,
        max_steer_rad: float = 0.366,
        steer_rate_radps: float = 2 * math.pi,
        max_drive_force_n: float = 8_000.0,
        engine_power_w: float = 200_000.0,
        max_brake_force_n: float = 15_000.0,
        brake_bias_front: float = 0.6,
        drive_bias_front: float = 0.5,
        drag_area_m2: float = 0.8,
        air_density_kgpm3: float = 1.2,
        rolling_resistance: float = 0.015,
        substeps: int = 4,
        wall_offset_m: float = 0.0,
        wall_elasticity: float = 0.3,
        wall_friction: float = 0.5,
        terminate_off_track: bool = True,
        max_time_s: float = 300.0,
        lookahead_m: tuple[float, ...] = (25.0, 50.0, 100.0),
        render_mode: str | None = None,
        screen_size_px: int = 600,
    ) -> None:
        for key, value in (
            ("mass_kg", mass_kg),
            ("yaw_inertia_kgm2", yaw_inertia_kgm2),
            ("length_m", length_m),
            ("width_m", width_m),
            ("wheelbase_m", wheelbase_m),
            ("mu", mu),
            ("rear_grip_factor", rear_grip_factor),
            ("cornering_stiffness_front_npr", cornering_stiffness_front_npr),
            ("cornering_stiffness_rear_npr", cornering_stiffness_rear_npr),
            ("max_steer_rad", max_steer_rad),
            ("steer_rate_radps", steer_rate_radps),
            ("max_drive_force_n", max_drive_force_n),
            ("engine_power_w", engine_power_w),
            ("max_brake_force_n", max_brake_force_n),
            ("max_time_s", max_time_s),
        ):
            if not (isinstance(value, int | float) and value > 0):
                raise ConfigError(f"simulator.{key} must be a number > 0, got {value!r}")
        for key, value in (
            ("drag_area_m2", drag_area_m2),
            ("air_density_kgpm3", air_density_kgpm3),
            ("rolling_resistance", rolling_resistance),
            ("wall_offset_m", wall_offset_m),
            ("wall_elasticity", wall_elasticity),
            ("wall_friction", wall_friction),
            ("start_speed_mps", start_speed_mps),
        ):
            if not (isinstance(value, int | float) and value >= 0):
                raise ConfigError(f"simulator.{key} must be a number >= 0, got {value!r}")
        if not 0 < cg_to_front_m < wheelbase_m:
            raise ConfigError(
                f"simulator.cg_to_front_m must be between 0 and wheelbase_m={wheelbase_m}, "
                f"got {cg_to_front_m!r}"
            )
        for key, value in (
            ("brake_bias_front", brake_bias_front),
            ("drive_bias_front", drive_bias_front),
        ):
            if not (isinstance(value, int | float) and 0 <= value <= 1):
                raise ConfigError(f"simulator.{key} must be in [0, 1], got {value!r}")
        if not isinstance(substeps, int) or substeps < 1:
            raise ConfigError(f"simulator.substeps must be a whole number >= 1, got {substeps!r}")
        if end_m is None and (not isinstance(laps, int) or laps < 1):
            raise ConfigError(f"simulator.laps must be a whole number >= 1, got {laps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"simulator.render_mode must be one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.track: Track = load_track(track)
        if section is not None:
            named = self.track.section(section)
            start_m, end_m = named.start_m, named.end_m
        if not 0 <= start_m < self.track.length_m:
            raise ConfigError(
                f"simulator.start_m must be in [0, {self.track.length_m:.2f}) m "
                f"(the track length), got {start_m!r}"
            )
        if end_m is None:
            if not self.track.closed:
                raise ConfigError("simulator.end_m is required on an open track (laps need a loop)")
            self.section_length_m = laps * self.track.length_m
        else:
            try:
                self.section_length_m = self.track.check_section(float(start_m), float(end_m))
            except MacrolabError as error:
                raise ConfigError(f"simulator section: {error}") from None
        self.start_m = float(start_m)
        self.end_m = None if end_m is None else float(end_m)
        self.laps = int(laps)
        self.start_speed_mps = float(start_speed_mps)

        self.mass_kg = float(mass_kg)
        self.yaw_inertia_kgm2 = float(yaw_inertia_kgm2)
        self.length_m = float(length_m)
        self.width_m = float(width_m)
        self.cg_to_front_m = float(cg_to_front_m)
        self.cg_to_rear_m = float(wheelbase_m) - float(cg_to_front_m)
        self.grip_n = (
            float(mu) * self.mass_kg * GRAVITY_MPS2 * self.cg_to_rear_m / float(wheelbase_m),
            float(mu)
            * float(rear_grip_factor)
            * self.mass_kg
            * GRAVITY_MPS2
            * self.cg_to_front_m
            / float(wheelbase_m),
        )
        self.cornering_stiffness = (
            float(cornering_stiffness_front_npr),
            float(cornering_stiffness_rear_npr),
        )
        self.max_steer_rad = float(max_steer_rad)
        self.steer_rate_radps = float(steer_rate_radps)
        self.max_drive_force_n = float(max_drive_force_n)
        self.engine_power_w = float(engine_power_w)
        self.max_brake_force_n = float(max_brake_force_n)
        self.brake_bias_front = float(brake_bias_front)
        self.drive_bias_front = float(drive_bias_front)
        self.drag_factor = 0.5 * float(air_density_kgpm3) * float(drag_area_m2)
        self.rolling_resistance = float(rolling_resistance)
        self.substeps = int(substeps)
        self.substep_s = TICK_S / self.substeps
        self.wall_offset_m = float(wall_offset_m)
        self.wall_elasticity = float(wall_elasticity)
        self.wall_friction = float(wall_friction)
        self.terminate_off_track = bool(terminate_off_track)
        self.max_ticks = int(round(max_time_s / TICK_S))
        self.lookahead_m = tuple(float(d) for d in lookahead_m)
        self.screen_size_px = int(screen_size_px)

        wheelbase = float(wheelbase_m)
        self.axle_load_n = (
            self.mass_kg * GRAVITY_MPS2 * self.cg_to_rear_m / wheelbase,
            self.mass_kg * GRAVITY_MPS2 * self.cg_to_front_m / wheelbase,
        )
        self.axle_mass_kg = (self.axle_load_n[0] / GRAVITY_MPS2, self.axle_load_n[1] / GRAVITY_MPS2)
        self._segments, self._info = self.track.arrays()
        left, right = self.track.edges(step_m=2.0, margin_m=self.wall_offset_m)
        self._walls = (left, right)

        self.feature_names: tuple[str, ...] = (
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
            *(f"curvature_ahead_{_label(d)}m_1pm" for d in self.lookahead_m),
        )
        n = len(self.feature_names)
        self.observation_space = spaces.Box(
            np.full(n, -np.inf, np.float32), np.full(n, np.inf, np.float32), dtype=np.float32
        )
        self.action_space = spaces.Box(
            np.array([-1.0, 0.0, 0.0], np.float32),
            np.array([1.0, 1.0, 1.0], np.float32),
            dtype=np.float32,
        )
        self._screen = None
        self._background = None
        self._trail: list[tuple[float, float]] = []
        self._build_walls()
        self._place_car()

    # -- gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the car on the centre line at ``start_m``, aligned, at ``start_speed_mps``."""
        super().reset(seed=seed)
        self._place_car()
        observation, info = self._observe(wall_hit=False, section_time_s=None)
        if self.render_mode == "human":
            self.render()
        return observation, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``[steer, accel, brake]`` for one tick; reward = metres gained along the track."""
        steer, accel, brake = np.clip(
            np.asarray(action, dtype=np.float64).reshape(3),
            self.action_space.low,
            self.action_space.high,
        )
        self._wall_hit = False
        for _ in range(self.substeps):
            self._apply_tyre_forces(float(steer), float(accel), float(brake))
            self.space.step(self.substep_s)
        self._ticks += 1

        previous_distance = self._distance_m
        s, _, self._segment = kernels.project(
            self._segments, self._info, *self.body.position, self._segment
        )
        length = self.track.length_m
        delta = (s - self._track_m + length / 2) % length - length / 2
        self._track_m = s
        self._distance_m += delta
        laps_done = len(self._lap_times)
        while laps_done < self.laps and self._distance_m >= (laps_done + 1) * length:
            crossed = self._crossing_time_s(previous_distance, (laps_done + 1) * length)
            self._lap_times.append(crossed - sum(self._lap_times))
            laps_done += 1
        section_time_s = None
        if self._distance_m >= self.section_length_m:
            self._finished = True
            section_time_s = self._crossing_time_s(previous_distance, self.section_length_m)
        wall_hit = self._wall_hit
        terminated = self._finished or (wall_hit and self.terminate_off_track)
        truncated = not terminated and self._ticks >= self.max_ticks
        observation, info = self._observe(wall_hit=wall_hit, section_time_s=section_time_s)
        if self.render_mode is not None:
            self._trail.append((float(self.body.position.x), float(self.body.position.y)))
        if self.render_mode == "human":
            self.render()
        return observation, float(delta), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """Track map with walls, the car and its trail (``rgb_array``: H x W x 3 uint8)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        import pygame

        size = self.screen_size_px
        if self._background is None:
            self._background = self._draw_background(pygame)
        if self.render_mode == "human" and self._screen is None:
            pygame.display.init()
            pygame.display.set_caption("macrolab pymunk car")
            self._screen = pygame.display.set_mode((size, size))
        canvas = self._background.copy()
        if len(self._trail) > 1:
            pygame.draw.lines(
                canvas, (30, 110, 230), False, [self._to_px(p) for p in self._trail[-3000:]], 2
            )
        corners = [self.body.local_to_world(v) for v in self._chassis.get_vertices()]
        pygame.draw.polygon(canvas, (220, 30, 30), [self._to_px(c) for c in corners])
        pygame.draw.circle(canvas, (220, 30, 30), self._to_px(self.body.position), 3)
        if self.render_mode == "human":
            self._screen.blit(canvas, (0, 0))
            pygame.event.pump()
            pygame.display.flip()
            return None
        return np.transpose(pygame.surfarray.array3d(canvas), (1, 0, 2)).copy()

    def close(self) -> None:
        """Close the pygame window, if one was opened."""
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            self._screen = None

    # -- physics -------------------------------------------------------------------------

    def _build_walls(self) -> None:
        """The pymunk space and the track's walls, built once: they never move."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)  # seen from above; tyre forces do the work
        space.iterations = 10
        static = space.static_body
        walls = []
        for polyline in self._walls:
            for a, b in zip(polyline[:-1], polyline[1:], strict=True):
                wall = pymunk.Segment(static, tuple(a), tuple(b), 0.1)
                wall.elasticity = self.wall_elasticity
                wall.friction = self.wall_friction
                wall.collision_type = WALL_COLLISION_TYPE
                walls.append(wall)
        space.add(*walls)
        space.on_collision(CAR_COLLISION_TYPE, WALL_COLLISION_TYPE, begin=self._on_wall_contact)
        self.space = space
        self.body: pymunk.Body | None = None

    def _place_car(self) -> None:
        """A new car body at the start of the section (the old one and its contacts removed)."""
        space = self.space
        if self.body is not None:
            space.remove(self.body, self._chassis)
        body = pymunk.Body(self.mass_kg, self.yaw_inertia_kgm2)
        # The chassis box is centred on the middle of the car, the body's origin is the centre
        # of mass (cg_to_front_m behind the front axle), so the box sits a little off-centre.
        box_centre = 0.5 * (self.cg_to_front_m - self.cg_to_rear_m)
        half_l, half_w = 0.5 * self.length_m, 0.5 * self.width_m
        chassis = pymunk.Poly(
            body,
            [
                (box_centre + half_l, half_w),
                (box_centre - half_l, half_w),
                (box_centre - half_l, -half_w),
                (box_centre + half_l, -half_w),
            ],
            radius=0.05,
        )
        chassis.elasticity = 1.0
        chassis.friction = 1.0
        chassis.collision_type = CAR_COLLISION_TYPE
        x, y, heading = self.track.pose_at(self.start_m)
        body.position = (x, y)
        body.angle = heading
        body.velocity = (
            self.start_speed_mps * math.cos(heading),
            self.start_speed_mps * math.sin(heading),
        )
        space.add(body, chassis)
        self.body, self._chassis = body, chassis

        self._segment = int(kernels.segment_index(self._segments, self._info, self.start_m))
        self._ticks = 0
        self._distance_m = 0.0
        self._track_m = self.start_m
        self._lap_times: list[float] = []
        self._finished = False
        self._wall_hit = False
        self._wall_contacts = 0
        self._wheel_angle = 0.0
        self._trail = [(x, y)] if self.render_mode is not None else []

    def _on_wall_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        """pymunk ``begin`` callback: the car started touching a wall (the contact is solved)."""
        self._wall_hit = True
        self._wall_contacts += 1

    def _apply_tyre_forces(self, steer: float, accel: float, brake: float) -> None:
        """Set the chassis force and torque for one sub-step from the per-axle tyre model."""
        body = self.body
        dt = self.substep_s
        cos_h, sin_h = math.cos(body.angle), math.sin(body.angle)
        vx_world, vy_world = body.velocity
        u = cos_h * vx_world + sin_h * vy_world  # forward speed, body frame
        v = -sin_h * vx_world + cos_h * vy_world  # leftward speed, body frame
        r = body.angular_velocity
        target = steer * self.max_steer_rad
        turn = self.steer_rate_radps * dt
        delta = self._wheel_angle + max(-turn, min(turn, target - self._wheel_angle))
        self._wheel_angle = delta
        cos_d, sin_d = math.cos(delta), math.sin(delta)

        # Front axle, in the wheel's frame (rotated by the steering angle).
        vf_lat_body = v + r * self.cg_to_front_m
        uf = cos_d * u + sin_d * vf_lat_body
        vf = -sin_d * u + cos_d * vf_lat_body
        # Rear axle.
        ur = u
        vr = v - r * self.cg_to_rear_m

        speed = math.hypot(u, v)
        drive = 0.0
        if accel > 0.0:
            drive = accel * min(self.max_drive_force_n, self.engine_power_w / max(speed, 1.0))
        # Brakes and rolling resistance oppose the motion, together never more than stops the
        # car within this sub-step (they stop it; they do not reverse it).
        brake_force = brake * self.max_brake_force_n
        rolling = self.rolling_resistance * self.mass_kg * GRAVITY_MPS2
        resisting = brake_force + rolling
        stop = self.mass_kg * abs(u) / dt
        share = min(1.0, stop / resisting) if resisting > 0.0 else 0.0
        direction = 1.0 if u > 0.0 else (-1.0 if u < 0.0 else 0.0)
        fx_front = drive * self.drive_bias_front - direction * share * (
            brake_force * self.brake_bias_front
        )
        fx_rear = drive * (1.0 - self.drive_bias_front) - direction * share * (
            brake_force * (1.0 - self.brake_bias_front)
        )
        fy_front = self._lateral_force(0, uf, vf, dt)
        fy_rear = self._lateral_force(1, ur, vr, dt)
        fx_front, fy_front = _friction_circle(fx_front, fy_front, self.grip_n[0])
        fx_rear, fy_rear = _friction_circle(fx_rear, fy_rear, self.grip_n[1])

        # Back to the body frame, add resistances, then to the world frame.
        fx = cos_d * fx_front - sin_d * fy_front + fx_rear
        fy = sin_d * fx_front + cos_d * fy_front + fy_rear
        torque = self.cg_to_front_m * (sin_d * fx_front + cos_d * fy_front) - (
            self.cg_to_rear_m * fy_rear
        )
        drag = self.drag_factor * speed
        fx -= drag * u + direction * share * rolling
        fy -= drag * v
        body.force = (cos_h * fx - sin_h * fy, sin_h * fx + cos_h * fy)
        body.torque = torque

    def _lateral_force(self, axle: int, u: float, v: float, dt: float) -> float:
        """Linear tyre up to grip, never more than stops the axle's sideways slide this sub-step."""
        slip = math.atan2(v, max(abs(u), LOW_SPEED_MPS))
        force = -self.cornering_stiffness[axle] * slip
        stop = self.axle_mass_kg[axle] * abs(v) / dt
        return max(-stop, min(stop, force))

    # -- observation ---------------------------------------------------------------------

    def _crossing_time_s(self, previous_distance: float, target: float) -> float:
        """Time since the start when ``target`` metres were passed, interpolated in the tick."""
        gained = self._distance_m - previous_distance
        fraction = 1.0 if gained <= 0 else (target - previous_distance) / gained
        return (self._ticks - 1 + min(max(fraction, 0.0), 1.0)) * TICK_S

    def _observe(
        self, *, wall_hit: bool, section_time_s: float | None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        body = self.body
        x, y = body.position
        heading = body.angle
        s, lateral, self._segment = kernels.project(self._segments, self._info, x, y, self._segment)
        track_heading = kernels.heading_at(self._segments, self._info, s)
        heading_error = kernels.wrap_angle(heading - track_heading)
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        vx, vy = body.velocity
        u = cos_h * vx + sin_h * vy
        v = -sin_h * vx + cos_h * vy
        speed = math.hypot(vx, vy)
        observation = np.array(
            [
                self._distance_m,
                self._distance_m / self.section_length_m,
                lateral,
                lateral / self.track.half_width_m,
                heading_error,
                speed,
                v,
                body.angular_velocity,
                self._wheel_angle,
                kernels.curvature_at(self._segments, self._info, s),
                *(
                    kernels.curvature_at(self._segments, self._info, s + d)
                    for d in self.lookahead_m
                ),
            ],
            dtype=np.float32,
        )
        info = {
            "progress_m": self._distance_m,
            "track_position_m": float(s),
            "finished": self._finished,
            "off_track": wall_hit,
            "off_track_events": self._wall_contacts,
            "section_time_s": section_time_s,
            "lap_times_s": list(self._lap_times),
            "time_s": self._ticks * TICK_S,
            "x": float(x),
            "y": float(y),
            "heading_rad": float(kernels.wrap_angle(heading)),
            "lateral_m": float(lateral),
            "speed_mps": float(speed),
            "forward_speed_mps": float(u),
        }
        return observation, info

    # -- drawing -------------------------------------------------------------------------

    def _draw_background(self, pygame: Any) -> Any:
        left, right = self._walls
        points = np.concatenate([left, right])
        lo, hi = points.min(axis=0), points.max(axis=0)
        margin = 10.0
        self._scale = (self.screen_size_px - 2 * margin) / float(max(hi - lo))
        self._origin = lo - (max(hi - lo) - (hi - lo)) / 2
        self._margin = margin
        surface = pygame.Surface((self.screen_size_px, self.screen_size_px))
        surface.fill((70, 130, 60))
        centre = self.track.sample(step_m=2.0)[:, :2]
        road_px = max(2, int(round(self.track.width_m * self._scale)))
        pygame.draw.lines(
            surface, (90, 90, 90), self.track.closed, [self._to_px(p) for p in centre], road_px
        )
        for edge in (left, right):
            pygame.draw.lines(surface, (240, 240, 240), False, [self._to_px(p) for p in edge], 2)
        start = self.track.pose_at(self.start_m, self.track.half_width_m)
        end = self.track.pose_at(self.start_m, -self.track.half_width_m)
        pygame.draw.line(surface, (250, 200, 0), self._to_px(start[:2]), self._to_px(end[:2]), 2)
        return surface

    def _to_px(self, point: Any) -> tuple[int, int]:
        x = (float(point[0]) - self._origin[0]) * self._scale + self._margin
        y = (float(point[1]) - self._origin[1]) * self._scale + self._margin
        return int(round(x)), int(round(self.screen_size_px - y))


def _friction_circle(fx: float, fy: float, limit: float) -> tuple[float, float]:
    """Scale an axle's combined force down to the grip limit."""
    magnitude = math.hypot(fx, fy)
    if magnitude <= limit:
        return fx, fy
    scale = limit / magnitude
    return fx * scale, fy * scale


def _label(distance_m: float) -> str:
    return f"{distance_m:g}".replace(".", "p")


@register("simulator", "pymunk")
def make_pymunk_car(
    track: str = "e_track_5",
    section: str | None = None,
    start_m: float = 0.0,
    end_m: float | None = None,
    laps: int = 1,
    start_speed_mps: float = 0.0,
    mass_kg: float = 1150.0,
    yaw_inertia_kgm2: float = 1800.0,
    length_m: float = 4.6,
    width_m: float = 1.95,
    wheelbase_m: float = 2.6,
    cg_to_front_m: float = 1.25,
    mu: float = 1.2,
    rear_grip_factor: float = 1.1,
    cornering_stiffness_front_npr: float = 80_000.0,
    cornering_stiffness_rear_npr: float = 90_000.0,
    max_steer_rad: float = 0.366,
    steer_rate_radps: float = 2 * math.pi,
    max_drive_force_n: float = 8_000.0,
    engine_power_w: float = 200_000.0,
    max_brake_force_n: float = 15_000.0,
    brake_bias_front: float = 0.6,
    drive_bias_front: float = 0.5,
    drag_area_m2: float = 0.8,
    air_density_kgpm3: float = 1.2,
    rolling_resistance: float = 0.015,
    substeps: int = 4,
    wall_offset_m: float = 0.0,
    wall_elasticity: float = 0.3,
    wall_friction: float = 0.5,
    terminate_off_track: bool = True,
    max_time_s: float = 300.0,
    lookahead_m: tuple[float, ...] | list[float] = (25.0, 50.0, 100.0),
    render_mode: str | None = None,
    screen_size_px: int = 600,
) -> PymunkCarEnv:
    """A pymunk rigid-body car with tyre forces on a track whose edges are walls."""
    return PymunkCarEnv(
        track=track,
        section=section,
        start_m=start_m,
        end_m=end_m,
        laps=laps,
        start_speed_mps=start_speed_mps,
        mass_kg=mass_kg,
        yaw_inertia_kgm2=yaw_inertia_kgm2,
        length_m=length_m,
        width_m=width_m,
        wheelbase_m=wheelbase_m,
        cg_to_front_m=cg_to_front_m,
        mu=mu,
        rear_grip_factor=rear_grip_factor,
        cornering_stiffness_front_npr=cornering_stiffness_front_npr,
        cornering_stiffness_rear_npr=cornering_stiffness_rear_npr,
        max_steer_rad=max_steer_rad,
        steer_rate_radps=steer_rate_radps,
        max_drive_force_n=max_drive_force_n,
        engine_power_w=engine_power_w,
        max_brake_force_n=max_brake_force_n,
        brake_bias_front=brake_bias_front,
        drive_bias_front=drive_bias_front,
        drag_area_m2=drag_area_m2,
        air_density_kgpm3=air_density_kgpm3,
        rolling_resistance=rolling_resistance,
        substeps=substeps,
        wall_offset_m=wall_offset_m,
        wall_elasticity=wall_elasticity,
        wall_friction=wall_friction,
        terminate_off_track=terminate_off_track,
        max_time_s=max_time_s,
        lookahead_m=tuple(lookahead_m),
        render_mode=render_mode,
        screen_size_px=screen_size_px,
    )
