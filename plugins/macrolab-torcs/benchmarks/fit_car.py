"""Fit the built-in car's longitudinal parameters to TORCS's car1-trb1, and show the fit.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/fit_car.py

Two manoeuvres on E-Track 5's first straight (0-100 m), driven on TORCS and on the built-in
simulator by the same centreline P controller: (1) full throttle from standstill; (2) full
throttle to 60 m, then full brake to a stop. The built-in car's ``power_w``,
``max_drive_force_n``, ``max_brake_force_n`` and ``mu`` (its friction circle: it limits
traction and braking on a straight, and cornering) are fitted (Nelder-Mead on the squared
speed difference at the same game times); the default and fitted speed traces are printed
beside TORCS's. Straight-line manoeuvres only: ``mu`` fitted from traction says nothing
certain about cornering, the tyre curve and yaw dynamics are not fitted, and the fit is on one
track's straight (a heuristic, not an identification).
"""

from __future__ import annotations

import math

import numpy as np
from macrolab.simulators.track_driving.car import CarParameters
from macrolab.simulators.track_driving.env import TrackDrivingEnv
from scipy.optimize import minimize

from macrolab_torcs.env import TorcsEnv

FITTED = ("power_w", "max_drive_force_n", "max_brake_force_n", "mu")
BRAKE_AT_M = 60.0
STRAIGHT_M = 100.0


def steer(observation: np.ndarray, names: tuple[str, ...]) -> float:
    heading = observation[names.index("heading_error_rad")]
    lateral = observation[names.index("lateral_m")]
    return max(-1.0, min(1.0, -(1.5 * heading + 0.08 * lateral)))


def trace(env, braking: bool) -> tuple[np.ndarray, np.ndarray]:
    """(time s, speed m/s) of one manoeuvre, up to the end of the straight or a stop."""
    names = tuple(env.unwrapped.feature_names)
    observation, info = env.reset(seed=0)
    times, speeds = [0.0], [0.0]
    braking_now = False
    for _ in range(2000):
        braking_now = braking_now or (braking and info["progress_m"] >= BRAKE_AT_M)
        action = [
            steer(observation, names),
            0.0 if braking_now else 1.0,
            1.0 if braking_now else 0.0,
        ]
        observation, _, terminated, truncated, info = env.step(action)
        times.append(info["time_s"])
        speeds.append(info["speed_mps"])
        if info["progress_m"] >= STRAIGHT_M or (braking_now and info["speed_mps"] < 0.5):
            break
        if terminated or truncated:
            break
    return np.array(times), np.array(speeds)


def builtin_traces(params: dict[str, float]) -> list[tuple[np.ndarray, np.ndarray]]:
    env = TrackDrivingEnv(end_m=None, car={**CarParameters().as_dict(), **params})
    try:
        return [trace(env, False), trace(env, True)]
    finally:
        env.close()


def error(torcs: list, builtin: list) -> float:
    total, count = 0.0, 0
    for (t_ref, v_ref), (t, v) in zip(torcs, builtin, strict=True):
        v_at = np.interp(t_ref, t, v, right=np.nan)
        valid = np.isfinite(v_at)
        total += float(np.sum((v_at[valid] - v_ref[valid]) ** 2)) + 25.0 * np.sum(~valid)
        count += len(v_ref)
    return math.sqrt(total / count)


def main() -> None:
    env = TorcsEnv(end_m=None, laps=1)
    try:
        torcs = [trace(env, False), trace(env, True)]
    finally:
        env.close()
    default = CarParameters()
    start = np.array([getattr(default, name) for name in FITTED])

    def objective(log_scale: np.ndarray) -> float:
        params = dict(zip(FITTED, start * np.exp(log_scale), strict=True))
        return error(torcs, builtin_traces(params))

    simplex = np.vstack([np.zeros(len(FITTED)), 0.5 * np.eye(len(FITTED))])  # +65% steps
    result = minimize(objective, np.zeros(len(FITTED)), method="Nelder-Mead",
                      options={"initial_simplex": simplex, "xatol": 0.005, "fatol": 0.002,
                               "maxfev": 150})  # fmt: skip
    fitted = dict(zip(FITTED, start * np.exp(result.x), strict=True))
    before = builtin_traces({})
    after = builtin_traces(fitted)
    print("parameter            default     fitted")
    for name in FITTED:
        print(f"{name:20s} {getattr(default, name):9.4g} {fitted[name]:10.4g}")
    print(
        f"RMS speed error vs TORCS: default {error(torcs, before):.2f} m/s, "
        f"fitted {error(torcs, after):.2f} m/s ({result.nfev} evaluations)"
    )
    for label, k in (("full throttle from rest", 0), (f"throttle, brake at {BRAKE_AT_M:g} m", 1)):
        t_ref, v_ref = torcs[k]
        print(f"{label}: speed m/s at t =   TORCS  built-in default  built-in fitted")
        for t in np.arange(1.0, t_ref[-1] + 1e-9, 1.0):
            row = [np.interp(t, *pair, right=np.nan) for pair in (torcs[k], before[k], after[k])]
            print(f"  {t:4.1f} s  {row[0]:8.2f} {row[1]:12.2f} {row[2]:16.2f}")


if __name__ == "__main__":
    main()
