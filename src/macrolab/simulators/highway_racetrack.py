"""highway-env's ``racetrack-v0`` behind macrolab's simulator interface.

The adapter owns a highway-env racetrack (continuous longitudinal + lateral control, no other
vehicles) and turns it into the same per-tick env as the built-in simulator: the action is the
movement vector ``[steer, accel, brake]`` held for one 20 ms tick, the observation a flat Box of
named track-relative features, and ``info`` carries section timing and off-track events.

Mapping of the action (documented in ``docs/simulators_pymunk_highway.md``):

* acceleration [m/s^2] = ``accel * max_accel_mps2 - brake * max_brake_mps2``, limited so braking
  stops the car rather than reversing it, then mapped linearly onto highway-env's normalised
  longitudinal action over its ``acceleration_range = (-max_brake_mps2, max_accel_mps2)``, so
  0 (nothing pressed) is exactly zero acceleration;
* steering angle [rad] = ``steer * max_steering_rad`` with positive steer = left. highway-env
  draws its world with y pointing down and a positive steering angle turns right on its
  screen, so the adapter negates the steering and reports positions in a y-up frame
  (``y = -y_highway``): in that frame positive steer, positive heading error and positive
  lateral offset all mean left, as in TORCS and the built-in simulator.

Time: highway-env advances ``1 / policy_frequency`` per ``step()`` in
``simulation_frequency / policy_frequency`` integration sub-steps. The adapter sets
``policy_frequency = 50`` so one ``step()`` is exactly one tick, and ``simulation_frequency`` to
a multiple of 50 (default 50: one integration step of 20 ms per tick).

Track: the distance along the track is measured on the road's centre line (between the outer
edges of all lanes), built from highway-env's own lane geometry; the lateral offset is measured
from that centre line. The car is off the track when ``|lateral| > half the road width +
off_track_margin_m`` (5 m for racetrack-v0's two 5 m lanes). highway-env's own
``vehicle.on_road`` is not used: racetrack-v0's lanes are up to 0.1 m apart in places, so a car
driving on the line between them counts as off-road there.
"""

from __future__ import annotations

import bisect
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.errors import ConfigError
from macrolab.registry import register
from macrolab.simulators import common
from macrolab.simulators.base import DrivingEnv, with_noise
from macrolab.units import TICK_MS, TICK_S

#: Racetrack envs of highway-env this adapter can drive (they share the lane-graph layout).
SUPPORTED_ENV_IDS: tuple[str, ...] = (
    "racetrack-v0",
    "racetrack-v1",
    "racetrack-large-v0",
    "racetrack-large-v1",
    "racetrack-oval-v0",
    "racetrack-oval-v1",
)

POLICY_FREQUENCY_HZ = 1000 // TICK_MS


@dataclass(frozen=True)
class _Edge:
    """One road piece of the lane graph: its reference lane and centre-line geometry."""

    lane: Any  # highway_env.road.lane.AbstractLane, lane 0 of the edge
    start_m: float  # distance along the centre line where the edge starts
    length_m: float  # centre-line length
    scale: float  # centre-line metres per metre along lane 0
    centre_offset_m: float  # lateral offset of the centre line from lane 0 (highway frame)
    half_width_m: float  # half the road width
    curvature_1pm: float  # centre-line curvature, y-up frame, positive = left turn
    circle_lane_m: float  # a full circle in metres along lane 0 (0 for a straight)


class RacetrackCentreline:
    """The road centre line of a highway-env racetrack, built from its lane graph.

    Distances are measured along the centre of the road (the middle between the outer edges of
    all lanes), in the order the lane graph runs from its first node back to it.
    """

    def __init__(self, network: Any) -> None:
        from highway_env.road.lane import CircularLane

        graph = network.graph
        first = next(iter(graph))
        edges: list[_Edge] = []
        node, start_m, seen = first, 0.0, set()
        while True:
            if node in seen:
                raise ConfigError(f"highway racetrack: lane graph revisits node {node!r}")
            seen.add(node)
            to = next(iter(graph[node]))
            lanes = graph[node][to]
            lane = lanes[0]
            width = float(lane.width_at(0.0))
            centre_offset = (len(lanes) - 1) * width / 2.0
            if isinstance(lane, CircularLane):
                radius_c = lane.radius - centre_offset * lane.direction
                scale = radius_c / lane.radius
                curvature = -lane.direction / radius_c
                circle = 2 * math.pi * lane.radius
            else:
                scale, curvature, circle = 1.0, 0.0, 0.0
            length = float(lane.length) * scale
            edges.append(
                _Edge(
                    lane,
                    start_m,
                    length,
                    scale,
                    centre_offset,
                    len(lanes) * width / 2,
                    curvature,
                    circle,
                )  # fmt: skip
            )
            start_m += length
            node = to
            if node == first:
                break
        self.edges = edges
        self.starts = [edge.start_m for edge in edges]
        self.length_m = start_m

    def edge_at(self, distance_m: float) -> int:
        """Index of the edge containing ``distance_m`` (wrapped onto one lap)."""
        d = distance_m % self.length_m
        return max(0, bisect.bisect_right(self.starts, d) - 1)

    def curvature_at(self, distance_m: float) -> float:
        """Centre-line curvature [1/m] at a distance along the track (positive = left)."""
        return self.edges[self.edge_at(distance_m)].curvature_1pm

    def pose_at(self, distance_m: float, lateral_m: float = 0.0) -> tuple[np.ndarray, float]:
        """Position and track heading, in highway-env's frame, ``lateral_m`` left of the centre
        line at a distance along it (highway-env's lateral axis points right)."""
        edge = self.edges[self.edge_at(distance_m)]
        along_lane = (distance_m % self.length_m - edge.start_m) / edge.scale
        position = edge.lane.position(along_lane, edge.centre_offset_m - lateral_m)
        return np.asarray(position, dtype=float), float(edge.lane.heading_at(along_lane))

    def project(
        self, position: np.ndarray, heading: float, hint: int
    ) -> tuple[float, float, float, int]:
        """(distance along, lateral offset, heading error, edge) in the y-up frame.

        highway-env's own nearest-lane search picks the wrong piece where its lanes overlap at
        a junction (the last arc of racetrack-v0 ends 1.2 m past the start of the straight),
        so the car stays on the edge it was on (``hint``) while that edge holds it along its
        length, and otherwise moves to the neighbour (or, far off the road, any edge) it is
        nearest to. Lateral offset and heading error are positive to the left.
        """
        n = len(self.edges)
        along_lane, lateral_lane, gap = self._local(hint, position)
        index = hint
        edge = self.edges[hint]
        if gap > abs(lateral_lane - edge.centre_offset_m) or gap > 2 * edge.half_width_m:
            local = {i: self._local(i, position) for i in ((hint + 1) % n, (hint - 1) % n)}
            best = min(local, key=lambda i: local[i][2])
            if local[best][2] > 2 * self.edges[best].half_width_m:
                local = {i: self._local(i, position) for i in range(n)}
                best = min(local, key=lambda i: local[i][2])
            if local[best][2] < gap:
                index = best
                along_lane, lateral_lane, _ = local[best]
        edge = self.edges[index]
        along = min(max(along_lane * edge.scale, 0.0), edge.length_m)
        lateral = -(lateral_lane - edge.centre_offset_m)
        heading_error = -_wrap_to_pi(heading - edge.lane.heading_at(along_lane))
        return edge.start_m + along, lateral, heading_error, index

    def _local(self, index: int, position: np.ndarray) -> tuple[float, float, float]:
        """(along lane 0, lateral from lane 0, distance to the edge's centre-line piece)."""
        edge = self.edges[index]
        along_lane, lateral_lane = edge.lane.local_coordinates(position)
        if edge.circle_lane_m:
            # highway-env wraps the angle to +-pi around the arc's start, so on an arc longer
            # than half a circle the far end comes back as a negative distance: unwrap it
            circle = edge.circle_lane_m
            along_lane = min(
                (along_lane - circle, along_lane, along_lane + circle),
                key=lambda a: max(a * edge.scale - edge.length_m, 0.0) + max(-a, 0.0),
            )
        along = along_lane * edge.scale
        gap = (
            abs(lateral_lane - edge.centre_offset_m)
            + max(along - edge.length_m, 0.0)
            + max(-along, 0.0)
        )
        return float(along_lane), float(lateral_lane), float(gap)


def _wrap_to_pi(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class HighwayRacetrackEnv(DrivingEnv):
    """highway-env's racetrack driven with ``[steer, accel, brake]``, one 20 ms tick per step.

    Observation: the built-in simulator's named features
    (:func:`~macrolab.simulators.track_driving.compiled.feature_names`), measured on the road's
    centre line. Reward: metres gained along the track in the tick. An episode ends when the
    section is driven (``terminated``, ``info["finished"]``), when the car leaves the road if
    ``terminate_off_track`` (``terminated``, ``info["off_track"]``), or after ``max_time_s``
    (``truncated``).

    Args:
        env_id: the highway-env racetrack (one of :data:`SUPPORTED_ENV_IDS`).
        start_m: where the episode starts, metres along the centre line from the lane graph's
            first node (the start of the long straight in ``racetrack-v0``).
        end_m: where it ends; ``None`` drives ``laps`` whole laps from ``start_m``. An
            ``end_m`` below ``start_m`` runs through the start line.
        laps: whole laps to drive when ``end_m`` is ``None``.
        start_speed_mps: speed at the start, aligned with the track.
        start_lateral_m: lateral offset at the start (positive left).
        off_track_margin_m: how far past the road edge the car's centre may go before it is
            off the track.
        terminate_off_track: end the episode when the car leaves the road (else drive on).
        max_time_s: truncate after this long; ``None``: 30 s + 1 s per 5 m of section.
        lookahead_m: distances ahead for the ``curvature_ahead_<d>m_1pm`` features.
        max_accel_mps2: acceleration at full throttle.
        max_brake_mps2: deceleration at full brake.
        max_steering_rad: front-wheel angle at full steer.
        max_speed_mps: the car's speed limit (highway-env's ``Vehicle.MAX_SPEED`` is 40).
        simulation_frequency_hz: highway-env's integration rate, a multiple of 50.
        dynamical: highway-env's dynamic bicycle model (tyre slip) instead of its kinematic one.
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
        env_id: str = "racetrack-v0",
        start_m: float = 0.0,
        end_m: float | None = None,
        laps: int = 1,
        start_speed_mps: float = 0.0,
        start_lateral_m: float = 0.0,
        off_track_margin_m: float = 0.0,
        terminate_off_track: bool = True,
        max_time_s: float | None = None,
        lookahead_m: Sequence[float] = common.DEFAULT_LOOKAHEAD_M,
        max_accel_mps2: float = 5.0,
        max_brake_mps2: float = 5.0,
        max_steering_rad: float = math.pi / 4,
        max_speed_mps: float = 40.0,
        simulation_frequency_hz: int = 50,
        dynamical: bool = False,
        render_mode: str | None = None,
        render_size_px: int = 600,
    ) -> None:
        import highway_env  # noqa: F401  (registers the racetrack envs with gymnasium)

        _check_racetrack(env_id, simulation_frequency_hz)
        for key, value in (
            ("max_accel_mps2", max_accel_mps2),
            ("max_brake_mps2", max_brake_mps2),
            ("max_steering_rad", max_steering_rad),
            ("max_speed_mps", max_speed_mps),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise ConfigError(f"simulator.{key} must be a number > 0, got {value!r}")
        if end_m is None:
            common.check_laps(laps)
        if not 0 <= start_speed_mps <= max_speed_mps:
            raise ConfigError(
                f"simulator.start_speed_mps must be in [0, max_speed_mps={max_speed_mps}], "
                f"got {start_speed_mps!r}"
            )
        super().__init__(
            render_mode=render_mode,
            lookahead_m=lookahead_m,
            start_speed_mps=start_speed_mps,
            start_lateral_m=start_lateral_m,
            terminate_off_track=terminate_off_track,
        )
        self.env_id = env_id
        self.max_accel_mps2 = float(max_accel_mps2)
        self.max_brake_mps2 = float(max_brake_mps2)
        self.max_steering_rad = float(max_steering_rad)
        self.max_speed_mps = float(max_speed_mps)
        self.off_track_margin_m = float(off_track_margin_m)
        self.highway = self._make_highway(simulation_frequency_hz, dynamical, render_size_px)
        self.centreline = RacetrackCentreline(self.highway.road.network)
        self._set_racetrack_section(start_m, end_m, laps, max_time_s)
        self._set_observation_bounds(
            *common.feature_bounds(
                self.feature_names,
                max_curvature_1pm=max(abs(edge.curvature_1pm) for edge in self.centreline.edges),
                wheel_lock_rad=self.max_steering_rad,
            )
        )
        self._clear_clocks()

    def _make_highway(
        self, simulation_frequency_hz: int, dynamical: bool, render_size_px: int
    ) -> Any:
        """highway-env's racetrack, configured to one tick per step, reset once."""
        config = {
            # Our features replace highway-env's observation; the cheapest type keeps
            # highway-env from building a pandas frame every tick that nobody reads.
            "observation": {"type": "AttributesObservation", "attributes": ["time"]},
            "action": {
                "type": "ContinuousAction",
                "longitudinal": True,
                "lateral": True,
                "acceleration_range": (-self.max_brake_mps2, self.max_accel_mps2),
                "steering_range": (-self.max_steering_rad, self.max_steering_rad),
                "speed_range": (0.0, self.max_speed_mps),
                "dynamical": bool(dynamical),
                "clip": True,
            },
            "other_vehicles": 0,
            "policy_frequency": POLICY_FREQUENCY_HZ,
            "simulation_frequency": int(simulation_frequency_hz),
            "duration": 1e9,  # the adapter truncates by max_time_s itself
            "terminate_off_road": False,
            "show_trajectories": self.render_mode is not None,
            "screen_width": int(render_size_px),
            "screen_height": int(render_size_px),
        }
        with warnings.catch_warnings():
            # racetrack-v0 is "out of date" for gymnasium's registry: v1 only changes how
            # neighbouring vehicles are found, which does not matter without other vehicles.
            warnings.simplefilter("ignore", DeprecationWarning)
            highway = gym.make(self.env_id, config=config, render_mode=self.render_mode).unwrapped
        highway.reset(seed=0)
        return highway

    def _set_racetrack_section(
        self, start_m: float, end_m: float | None, laps: int, max_time_s: float | None
    ) -> None:
        """The section on the racetrack's centre line (checked against its length)."""
        track_length = self.centreline.length_m
        if not 0 <= start_m < track_length:
            raise ConfigError(
                f"simulator.start_m must be in [0, {track_length:.2f}) m (the track length), "
                f"got {start_m!r}"
            )
        if end_m is not None and not 0 <= end_m <= track_length:
            raise ConfigError(
                f"simulator.end_m must be in [0, {track_length:.2f}] m, got {end_m!r}"
            )
        half_width = self.centreline.edges[self.centreline.edge_at(start_m)].half_width_m
        if not abs(self.start_lateral_m) < half_width:
            raise ConfigError(
                f"simulator.start_lateral_m must be on the road (|lateral| < {half_width} m), "
                f"got {self.start_lateral_m!r}"
            )
        if end_m is None:
            length = laps * track_length
        else:
            length = (float(end_m) - float(start_m)) % track_length or track_length
        self._set_section(start_m, end_m, length, laps, max_time_s)

    def _clear_clocks(self) -> None:
        self._ticks = 0
        self._edge = self.centreline.edge_at(self.start_m)
        self._progress_m = 0.0
        self._track_m = self.start_m
        self._lap_times: list[float] = []
        self._lap_start_s = 0.0
        self._section_time_s: float | None = None
        self._status = 0
        self._off_track = False
        self._off_track_events = 0

    # -- the simulator's own part of the skeleton ----------------------------------------

    def _before_start(self) -> None:
        """Reset highway-env's road, seeded from this episode's generator."""
        self.highway.reset(seed=int(self.np_random.integers(2**31 - 1)))

    def _start(self, lateral_m: float, speed_mps: float, heading_rad: float) -> None:
        vehicle = self.highway.vehicle
        position, heading = self.centreline.pose_at(self.start_m, self.start_lateral_m + lateral_m)
        vehicle.position = position
        vehicle.heading = heading - heading_rad  # highway-env's headings turn the other way
        vehicle.speed = min(max(self.start_speed_mps + speed_mps, 0.0), self.max_speed_mps)
        vehicle.on_state_update()
        self._clear_clocks()
        self._project()

    def _tick(self, steer: float, accel: float, brake: float) -> tuple[float, int]:
        vehicle = self.highway.vehicle
        acceleration = accel * self.max_accel_mps2 - brake * self.max_brake_mps2
        # Braking stops the car rather than reversing it, and the speed limit is a hard cap
        # (highway-env only pulls a car back once it is over its limit).
        acceleration = min(
            max(acceleration, -vehicle.speed / TICK_S),
            max(0.0, (self.max_speed_mps - vehicle.speed) / TICK_S),
        )
        longitudinal = (
            2.0 * (acceleration + self.max_brake_mps2) / (self.max_accel_mps2 + self.max_brake_mps2)
            - 1.0
        )
        self.highway.step(np.array([longitudinal, -steer], dtype=np.float32))
        if vehicle.speed < 0.0:  # rounding of the stopping deceleration: a stop is a stop
            vehicle.speed = 0.0
        self._ticks += 1
        before = self._progress_m
        self._advance_progress()
        was_off = self._off_track
        self._off_track = abs(self._lateral) > self._half_width() + self.off_track_margin_m
        if self._off_track and not was_off:
            self._off_track_events += 1
        return self._end_tick(before, failed=self._off_track and self.terminate_off_track)

    def _advance_progress(self) -> None:
        """Progress along the centre line since the last tick, and the laps it completed."""
        before = self._progress_m
        track_m = self._project()
        length = self.centreline.length_m
        self._progress_m += (track_m - self._track_m + length / 2) % length - length / 2
        self._track_m = track_m
        self._lap_start_s = common.record_laps(
            self._lap_times,
            self._lap_start_s,
            laps=self.laps,
            lap_length_m=length,
            ticks=self._ticks,
            before_m=before,
            after_m=self._progress_m,
        )

    def _mark_trail(self) -> None:
        """Nothing: highway-env draws the car's trajectory itself."""

    def _render(self) -> np.ndarray | None:
        """highway-env's view of the road, centred on the car (``rgb_array``: H x W x 3)."""
        if self.highway.viewer is None and self.render_mode == "rgb_array":
            from highway_env.envs.common.graphics import EnvViewer

            # highway-env switches its viewer off whenever SDL_VIDEODRIVER=dummy, which is
            # exactly the headless case rgb_array is for; offscreen drawing needs no display.
            self.highway.viewer = EnvViewer(self.highway)
            self.highway.viewer.enabled = True
        return self.highway.render()

    def close(self) -> None:
        """Close highway-env's viewer."""
        self.highway.close()

    # -- internals -----------------------------------------------------------------------

    def _project(self) -> float:
        """Project the car on the centre line; keeps lateral offset and heading error."""
        vehicle = self.highway.vehicle
        track_m, self._lateral, self._heading_error, self._edge = self.centreline.project(
            vehicle.position, vehicle.heading, self._edge
        )
        return track_m

    def _half_width(self) -> float:
        return self.centreline.edges[self._edge].half_width_m

    def _body_rates(self) -> tuple[float, float, float]:
        """(lateral speed, yaw rate, front-wheel angle) in the y-up frame (positive = left).

        highway-env's kinematic model moves the car at its slip angle ``beta`` =
        atan(tan(steering) / 2) and turns it at ``speed * sin(beta) / (length / 2)``; its
        dynamic model keeps both as state.
        """
        vehicle = self.highway.vehicle
        steering = float(vehicle.action.get("steering", 0.0)) if vehicle.action else 0.0
        if hasattr(vehicle, "lateral_speed"):
            return -float(vehicle.lateral_speed), -float(vehicle.yaw_rate), -steering
        beta = math.atan(0.5 * math.tan(steering))
        lateral_speed = float(vehicle.speed) * math.sin(beta)
        yaw_rate = lateral_speed / (vehicle.LENGTH / 2)
        return -lateral_speed, -yaw_rate, -steering

    def _features(self) -> list[float]:
        vehicle = self.highway.vehicle
        track_m = self._track_m
        lateral_speed, yaw_rate, wheel_angle = self._body_rates()
        values = [
            self._progress_m,
            self._progress_m / self.section_length_m,
            self._lateral,
            self._lateral / self._half_width(),
            self._heading_error,
            float(vehicle.speed),
            lateral_speed,
            yaw_rate,
            wheel_angle,
            self.centreline.curvature_at(track_m),
        ]
        return values + [self.centreline.curvature_at(track_m + d) for d in self.lookahead_m]

    def _info(self) -> dict[str, Any]:
        vehicle = self.highway.vehicle
        return common.driving_info(
            progress_m=self._progress_m,
            track_position_m=self._track_m,
            status=self._status,
            off_track=self._off_track,
            off_track_events=self._off_track_events,
            section_time_s=self._section_time_s,
            lap_times_s=self._lap_times,
            time_s=self._ticks * TICK_S,
            x=float(vehicle.position[0]),
            y=-float(vehicle.position[1]),
            heading_rad=-_wrap_to_pi(float(vehicle.heading)),
            lateral_m=self._lateral,
            speed_mps=float(vehicle.speed),
        )


def _check_racetrack(env_id: str, simulation_frequency_hz: Any) -> None:
    """One line unless ``env_id`` is a supported racetrack and the rate a multiple of 50 Hz."""
    if env_id not in SUPPORTED_ENV_IDS:
        raise ConfigError(
            f"simulator.env_id: unknown racetrack {env_id!r}; "
            f"expected one of: {', '.join(SUPPORTED_ENV_IDS)}"
        )
    if (
        isinstance(simulation_frequency_hz, bool)
        or not isinstance(simulation_frequency_hz, int)
        or simulation_frequency_hz <= 0
        or simulation_frequency_hz % POLICY_FREQUENCY_HZ
    ):
        raise ConfigError(
            "simulator.simulation_frequency_hz must be a positive multiple of "
            f"{POLICY_FREQUENCY_HZ} (one step = one {TICK_MS} ms tick), "
            f"got {simulation_frequency_hz!r}"
        )


#: The registered factory of ``simulator=highway_racetrack`` and ``macrolab/HighwayRacetrack-v0``:
#: :class:`HighwayRacetrackEnv`'s parameters plus the noise keys
#: (:func:`~macrolab.simulators.base.with_noise`).
make_env = with_noise(HighwayRacetrackEnv)

register("simulator", "highway_racetrack")(make_env)
