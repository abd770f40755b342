"""Straight-line braking of the built-in car at speed: does a yaw disturbance die out?

    python tests/tracks/braking_stability.py

From each speed on a-speedway's straight, the car brakes at each pedal level with the wheel
turned one default step (0.02) for 0.1 s and then held straight; the yaw rate 1.2 s later says
whether the disturbance died out (about 0) or lives on (the rear stepping out under braking:
the load moves to the front). ``scripted.FAST_BRAKING_MPS`` and ``FAST_BRAKE_MAX`` rest on it.
"""

from __future__ import annotations

import os

import numpy as np

from macrolab import registry
from macrolab.simulators.track_driving import compiled

SPEEDS_MPS = (35.0, 42.0, 48.0, 55.0)
BRAKES = (0.0, 0.2, 0.3, 0.5)


def yaw_after(speed_mps: float, brake: float, ticks: int = 60) -> float:
    """|yaw rate| (rad/s) ``ticks`` after the 0.1 s steer blip, braking at ``brake``."""
    env = registry.build(
        "simulator",
        {
            "name": "track_driving",
            "track": "a-speedway",
            "end_m": None,
            "start_speed_mps": speed_mps,
        },
    )
    env.reset(seed=0)
    for tick in range(ticks):
        env.step(np.array([0.02 if tick < 5 else 0.0, 0.0, brake], np.float32))
    yaw = abs(float(env.unwrapped.state[compiled.S_YAW_RATE]))
    env.close()
    return yaw


def main() -> None:
    """Print one line per speed: the yaw rate 1.2 s on at each brake level."""
    print("speed m/s  " + "  ".join(f"brake {b:.1f}" for b in BRAKES))
    for speed in SPEEDS_MPS:
        print(f"{speed:9.0f}  " + "  ".join(f"{yaw_after(speed, b):9.3f}" for b in BRAKES))
    print(f"(yaw rate in rad/s 1.2 s after the blip; load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
