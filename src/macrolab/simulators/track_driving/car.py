"""Car parameters of the built-in simulator: names, defaults, units, and the float64 array.

The defaults are a TORCS-like road-racing car (TORCS's ``car1-trb1`` class): 1,150 kg, 200 kW
at the rear wheels, 21 deg steering lock (TORCS ``steerLock`` 0.366 rad turned at up to
360 deg/s), grip mu 1.2. With them:

* an R100 bend is taken at about sqrt(mu g R) = 34 m/s; much faster and the tyres saturate and
  the car runs wide;
* top speed on a straight is 73 m/s (:func:`top_speed_mps`: power = drag + rolling resistance);
* full lock at speed drives the front tyres far past their peak slip angle: a violent scrub of
  speed and, with throttle or brake, a spin.

Every parameter is a keyword of the simulator config's ``car:`` node
(``conf/simulator/track_driving.yaml``), e.g. ``simulator.car.mu=1.0``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from macrolab.errors import ConfigError
from macrolab.simulators.common import check_car_numbers, parameters_from_config
from macrolab.units import GRAVITY_MPS2

# Layout of the float64 car array used by the compiled step (CAR_* = column index).
CAR_MASS = 0
CAR_YAW_INERTIA = 1
CAR_CG_TO_FRONT = 2
CAR_CG_TO_REAR = 3
CAR_CG_HEIGHT = 4
CAR_MU = 5
CAR_TYRE_B = 6
CAR_TYRE_C = 7
CAR_TYRE_E = 8
CAR_POWER = 9
CAR_MAX_DRIVE_FORCE = 10
CAR_ENGINE_BRAKE_FORCE = 11
CAR_MAX_BRAKE_FORCE = 12
CAR_BRAKE_FRONT_SHARE = 13
CAR_DRAG = 14  # 0.5 * air density * drag area (N s^2 / m^2)
CAR_ROLLING = 15
CAR_STEER_LOCK = 16
CAR_STEER_RATE = 17
CAR_OFF_TRACK_GRIP = 18
CAR_OFF_TRACK_ROLLING = 19
CAR_SUBSTEPS = 20
CAR_BLEND_SPEED = 21
CAR_REAR_GRIP_RATIO = 22
N_CAR = 23


@dataclass(frozen=True)
class CarParameters:
    """Physical parameters of the bicycle-model car (SI units), with TORCS-like defaults.

    Attributes:
        mass_kg: total mass with driver and fuel.
        yaw_inertia_kgm2: moment of inertia about the vertical axis.
        cg_to_front_m: centre of gravity to front axle (the wheelbase is front + rear).
        cg_to_rear_m: centre of gravity to rear axle.
        cg_height_m: height of the centre of gravity (longitudinal load transfer).
        mu: tyre-road friction coefficient: the friction circle's radius is mu * load per axle.
        tyre_b, tyre_c, tyre_e: Pacejka "magic formula" stiffness, shape and curvature factors of
            the lateral force ``F = mu Fz sin(C atan(B a - E (B a - atan(B a))))`` (slip angle
            ``a`` in rad); the defaults peak at 8.5 deg and slide at 81% of the peak beyond.
        power_w: engine power at the wheels (drive force = power / speed, rear-wheel drive).
        max_drive_force_n: drive force cap at low speed (first gear).
        engine_brake_force_n: retarding force with the accelerator released.
        max_brake_force_n: total brake force at full pedal, split front/rear.
        brake_front_share: fraction of the brake force on the front axle.
        air_density_kgpm3, drag_area_m2: aerodynamic drag ``0.5 rho CdA v^2``.
        rolling_coefficient: rolling resistance per unit weight.
        steer_lock_rad: front-wheel angle at full steer (TORCS ``steerLock``).
        steer_rate_radps: how fast the wheels turn towards the commanded angle (TORCS: 360 deg/s).
        off_track_grip: grip multiplier off the asphalt (TORCS's sides are grass).
        off_track_rolling: rolling resistance multiplier off the asphalt.
        substeps: integration steps per 20 ms tick.
        blend_speed_mps: below this speed the dynamic model blends into the kinematic one
            (tyre-slip models are singular at standstill).
        rear_grip_ratio: rear-axle grip relative to the front (wider rear tyres): above 1 the
            front slides first at the limit, so a car too fast for a bend runs wide
            (understeer) instead of spinning; throttle or brake can still break the rear away.
    """

    mass_kg: float = 1150.0
    yaw_inertia_kgm2: float = 1800.0
    cg_to_front_m: float = 1.25
    cg_to_rear_m: float = 1.35
    cg_height_m: float = 0.35
    mu: float = 1.2
    tyre_b: float = 14.0
    tyre_c: float = 1.4
    tyre_e: float = 0.0
    power_w: float = 200_000.0
    max_drive_force_n: float = 8_000.0
    engine_brake_force_n: float = 1_000.0
    max_brake_force_n: float = 15_000.0
    brake_front_share: float = 0.6
    air_density_kgpm3: float = 1.2
    drag_area_m2: float = 0.8
    rolling_coefficient: float = 0.015
    steer_lock_rad: float = 0.366
    steer_rate_radps: float = 2 * math.pi
    off_track_grip: float = 0.6
    off_track_rolling: float = 5.0
    substeps: int = 2
    blend_speed_mps: float = 6.0
    rear_grip_ratio: float = 1.1

    def __post_init__(self) -> None:
        check_car_numbers(self, ("tyre_e", "engine_brake_force_n", "rolling_coefficient"))
        if not 0 <= self.brake_front_share <= 1:
            raise ConfigError(
                f"simulator.car.brake_front_share must be in [0, 1], got {self.brake_front_share}"
            )
        if not 0 < self.off_track_grip <= 1:
            raise ConfigError(
                f"simulator.car.off_track_grip must be in (0, 1], got {self.off_track_grip}"
            )

    @classmethod
    def from_config(cls, config: dict | None) -> CarParameters:
        """Build from a config node, naming any unknown key and the accepted ones."""
        return parameters_from_config(cls, config)

    @property
    def wheelbase_m(self) -> float:
        """Front-to-rear axle distance."""
        return self.cg_to_front_m + self.cg_to_rear_m

    def as_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)

    def to_array(self) -> np.ndarray:
        """The float64[N_CAR] array the compiled step reads (layout: the ``CAR_*`` indices)."""
        car = np.zeros(N_CAR)
        car[CAR_MASS] = self.mass_kg
        car[CAR_YAW_INERTIA] = self.yaw_inertia_kgm2
        car[CAR_CG_TO_FRONT] = self.cg_to_front_m
        car[CAR_CG_TO_REAR] = self.cg_to_rear_m
        car[CAR_CG_HEIGHT] = self.cg_height_m
        car[CAR_MU] = self.mu
        car[CAR_TYRE_B] = self.tyre_b
        car[CAR_TYRE_C] = self.tyre_c
        car[CAR_TYRE_E] = self.tyre_e
        car[CAR_POWER] = self.power_w
        car[CAR_MAX_DRIVE_FORCE] = self.max_drive_force_n
        car[CAR_ENGINE_BRAKE_FORCE] = self.engine_brake_force_n
        car[CAR_MAX_BRAKE_FORCE] = self.max_brake_force_n
        car[CAR_BRAKE_FRONT_SHARE] = self.brake_front_share
        car[CAR_DRAG] = 0.5 * self.air_density_kgpm3 * self.drag_area_m2
        car[CAR_ROLLING] = self.rolling_coefficient
        car[CAR_STEER_LOCK] = self.steer_lock_rad
        car[CAR_STEER_RATE] = self.steer_rate_radps
        car[CAR_OFF_TRACK_GRIP] = self.off_track_grip
        car[CAR_OFF_TRACK_ROLLING] = self.off_track_rolling
        car[CAR_SUBSTEPS] = float(int(self.substeps))
        car[CAR_BLEND_SPEED] = self.blend_speed_mps
        car[CAR_REAR_GRIP_RATIO] = self.rear_grip_ratio
        return car


def drive_surplus_n(car: CarParameters, speed_mps: float) -> float:
    """Full throttle's force on the flat at ``speed_mps`` left after drag and rolling
    resistance: ``min(max_drive_force_n, power_w / v) - drag v^2 - rolling`` (N); below 1 m/s
    the drive force is the low-speed cap."""
    drag = 0.5 * car.air_density_kgpm3 * car.drag_area_m2
    rolling = car.rolling_coefficient * car.mass_kg * GRAVITY_MPS2
    drive = min(car.max_drive_force_n, car.power_w / max(speed_mps, 1.0))
    return drive - drag * speed_mps * speed_mps - rolling


def top_speed_mps(car: CarParameters) -> float:
    """Top speed on the flat at full throttle: power / v = drag + rolling resistance."""
    low, high = 1e-3, 1e4  # surplus > 0 at low, < 0 at high: bisect to the root
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if drive_surplus_n(car, middle) > 0 else (low, middle)
    return 0.5 * (low + high)


def cornering_speed_mps(car: CarParameters, radius_m: float) -> float:
    """Steady-state speed limit of a bend of ``radius_m`` on the flat: sqrt(mu g R)."""
    return math.sqrt(car.mu * GRAVITY_MPS2 * radius_m)


def grip_limited_speeds(
    car: CarParameters, curvature_1pm: np.ndarray, step_m: float, start_speed_mps: float = 0.0
) -> np.ndarray:
    """The fastest the car can be at each of evenly spaced points (``step_m`` apart) after a
    start at ``start_speed_mps`` on the first, and still take every bend after it: each point's
    :func:`cornering_speed_mps` (capped at :func:`top_speed_mps`), lowered going forwards by
    full throttle (:func:`drive_surplus_n`, at most ``mu g``) and backwards by braking at
    ``mu g``. A heuristic of flat ground and full grip (no load transfer), so a real car is at
    best near it."""
    top = top_speed_mps(car)
    curvature = np.abs(np.asarray(curvature_1pm, dtype=np.float64))
    with np.errstate(divide="ignore"):
        speeds = np.minimum(np.sqrt(car.mu * GRAVITY_MPS2 / curvature), top)
    grip = car.mu * GRAVITY_MPS2
    step = float(step_m)
    speeds[0] = min(speeds[0], max(float(start_speed_mps), 0.0))
    for i in range(1, len(speeds)):
        v = speeds[i - 1]
        accel = min(max(drive_surplus_n(car, v), 0.0) / car.mass_kg, grip)
        speeds[i] = min(speeds[i], math.sqrt(v * v + 2.0 * accel * step))
    for i in range(len(speeds) - 2, -1, -1):
        speeds[i] = min(speeds[i], math.sqrt(speeds[i + 1] ** 2 + 2.0 * grip * step))
    return speeds
