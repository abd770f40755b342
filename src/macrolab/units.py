"""Units and time, in one place.

Movements are normalised so that 0 means "no input": ``steer`` in [-1, 1] (positive steers
left, i.e. anticlockwise, like TORCS), ``accel`` and ``brake`` in [0, 1]. That makes the zero
padding of the paper's Eq. 4 mean "nothing pressed". Time is counted in ticks of
:data:`TICK_MS` milliseconds (TORCS calls its robots every 0.02 s); durations are stored in ms.

The paper's device scale (steer 40..60 with 50 centred; pedals 50..100 with 50 released, and 40
used for a released pedal in its Table 1) converts here and nowhere else.
"""

from __future__ import annotations

import numpy as np

TICK_MS = 20
TICK_S = TICK_MS / 1000.0

#: Standard gravity (m/s^2), the one value every simulator and the scripted driver use.
GRAVITY_MPS2 = 9.81

#: The driving movements, in the order of the paper's Eq. 9: wheel, accelerator, brake.
DRIVING_MOVEMENTS: tuple[str, str, str] = ("steer", "accel", "brake")

#: Valid range of each driving movement in normalised units.
MOVEMENT_RANGES: dict[str, tuple[float, float]] = {
    "steer": (-1.0, 1.0),
    "accel": (0.0, 1.0),
    "brake": (0.0, 1.0),
}

DEVICE_STEER_CENTRE = 50.0
DEVICE_STEER_HALF_RANGE = 10.0
DEVICE_PEDAL_RELEASED = 50.0
DEVICE_PEDAL_FULL = 100.0


def ms_to_ticks(duration_ms: np.ndarray | int) -> np.ndarray | int:
    """Whole ticks for a duration in ms (rounded to nearest, at least one tick)."""
    ticks = np.maximum(np.rint(np.asarray(duration_ms) / TICK_MS), 1).astype(np.int32)
    return int(ticks) if ticks.ndim == 0 else ticks


def expand_to_ticks(
    movements: np.ndarray, duration_ms: np.ndarray, dt_ms: int = TICK_MS
) -> np.ndarray:
    """Run-length movements back to one row per tick: each held ``duration_ms / dt_ms`` ticks,
    rounded to nearest and at least one (as :func:`ms_to_ticks` and the DTW kernels count)."""
    ticks = np.maximum(np.rint(np.asarray(duration_ms) / dt_ms), 1).astype(np.int64)
    return np.repeat(np.asarray(movements, np.float64), ticks, axis=0)


#: The values the paper's device scale can take: the wheel 40..60, the pedals up to 100 (at or
#: below 50 is released; Table 1 writes 40).
DEVICE_RANGES: dict[str, tuple[float, float]] = {
    "steer": (
        DEVICE_STEER_CENTRE - DEVICE_STEER_HALF_RANGE,
        DEVICE_STEER_CENTRE + DEVICE_STEER_HALF_RANGE,
    ),
    "accel": (0.0, DEVICE_PEDAL_FULL),
    "brake": (0.0, DEVICE_PEDAL_FULL),
}


def device_to_normalised(steer: float, accel: float, brake: float) -> tuple[float, float, float]:
    """Paper device scale to normalised units.

    Steer 40..60 (50 centred) maps to -1..1, with 60 the left end; pedals 50..100 map to 0..1
    and any value at or below 50 (Table 1 writes 40) means released.
    """
    s = (steer - DEVICE_STEER_CENTRE) / DEVICE_STEER_HALF_RANGE
    span = DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED
    a = (accel - DEVICE_PEDAL_RELEASED) / span
    b = (brake - DEVICE_PEDAL_RELEASED) / span
    return (float(np.clip(s, -1, 1)), float(np.clip(a, 0, 1)), float(np.clip(b, 0, 1)))


def normalised_to_device(steer: float, accel: float, brake: float) -> tuple[float, float, float]:
    """Normalised units to the paper's device scale (released pedals read 50)."""
    span = DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED
    return (
        DEVICE_STEER_CENTRE + DEVICE_STEER_HALF_RANGE * float(steer),
        DEVICE_PEDAL_RELEASED + span * float(accel),
        DEVICE_PEDAL_RELEASED + span * float(brake),
    )


#: One unit of the paper's device scale in normalised units, per driving movement: the wheel
#: reads whole numbers 40..60 (0.1 of the normalised range per unit), the pedals 50..100 (0.02).
DEVICE_QUANTUM: dict[str, float] = {
    "steer": 1.0 / DEVICE_STEER_HALF_RANGE,
    "accel": 1.0 / (DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED),
    "brake": 1.0 / (DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED),
}


def device_to_normalised_array(device: np.ndarray) -> np.ndarray:
    """Vectorised :func:`device_to_normalised` over rows ``[steer, accel, brake]`` (float64[..., 3])."""
    values = np.asarray(device, dtype=np.float64)
    span = DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED
    out = np.empty(values.shape, np.float64)
    out[..., 0] = np.clip((values[..., 0] - DEVICE_STEER_CENTRE) / DEVICE_STEER_HALF_RANGE, -1, 1)
    out[..., 1:] = np.clip((values[..., 1:] - DEVICE_PEDAL_RELEASED) / span, 0, 1)
    return out


def normalised_to_device_array(movements: np.ndarray) -> np.ndarray:
    """Vectorised :func:`normalised_to_device` over rows ``[steer, accel, brake]`` (float64[..., 3])."""
    values = np.asarray(movements, dtype=np.float64)
    span = DEVICE_PEDAL_FULL - DEVICE_PEDAL_RELEASED
    out = np.empty(values.shape, np.float64)
    out[..., 0] = DEVICE_STEER_CENTRE + DEVICE_STEER_HALF_RANGE * values[..., 0]
    out[..., 1:] = DEVICE_PEDAL_RELEASED + span * values[..., 1:]
    return out
