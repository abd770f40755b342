"""Fit the built-in car's cornering (and longitudinal) parameters to TORCS's car1-trb1.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/fit_cornering.py [--figure PNG]
        [--out JSON] [--maxfev 200]

Recorded TORCS drives, replayed on the built-in simulator with the same inputs:

1. step steers on E-Track 5's first straight: a speed controller brings the car to 15, 20 or
   25 m/s on the centreline, then the steer is held at +-0.08 or +-0.2 for 1.5 s (the speed
   controller still on): heading error, lateral offset and front-wheel angle against the
   time since the step, on both simulators (the same speed and steer, so the cornering
   response is compared, not the engine);
2. fit_car.py's two straight-line manoeuvres (full throttle from rest; brake at 60 m): speed
   against time, so the shared friction coefficient also keeps traction and braking right;
3. the check: the scripted driver's drive of the section (0-390 m) recorded on TORCS, its
   actions replayed open loop on the built-in car, default and fitted: heading error and
   lateral offset along the section, and where each leaves the track.

Nelder-Mead on log-scales, in two stages: the steering (:data:`STEERING`) from the front-wheel
angle alone, then :data:`DYNAMICS` (grip, tyre stiffness, rear/front grip, yaw inertia; the
engine and brake forces stay at fit_car.py's, but mu limits traction too, so the speed error
stays in the objective) on the sum of the squared RMS errors, each divided by its scale
(:data:`SCALES`: 0.5 m/s, 0.5 m, 0.05 rad, 0.01 rad). The fit is printed
(default, fitted), with each RMS before and after; ``--figure`` draws the check, ``--out``
writes the numbers (JSON). A heuristic identification: one car, one track, inputs held
constant; TORCS's simuv2 has load-sensitive tyres, a differential and suspension the bicycle
model has not.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver
from macrolab.simulators.track_driving.car import CarParameters
from macrolab.simulators.track_driving.env import TrackDrivingEnv
from scipy.optimize import minimize

from macrolab_torcs.env import TorcsEnv

#: The longitudinal fit of fit_car.py: the starting point of this one.
LONGITUDINAL = {
    "power_w": 269_600.0,
    "max_drive_force_n": 11_620.0,
    "max_brake_force_n": 37_580.0,
    "mu": 2.396,
}
#: Stage 1 (the steering, from the front-wheel angle alone) and stage 2 (the rest).
STEERING = ("steer_lock_rad", "steer_rate_radps")
DYNAMICS = ("mu", "tyre_b", "rear_grip_ratio", "yaw_inertia_kgm2")
FITTED = STEERING + DYNAMICS + ("power_w", "max_drive_force_n", "max_brake_force_n")
#: Each error's scale in the objective (what counts as "one unit off").
SCALES = {"speed_mps": 0.5, "lateral_m": 0.5, "heading_rad": 0.05, "wheel_rad": 0.01}
STEP_SPEEDS_MPS = (15.0, 20.0, 25.0)
STEP_STEERS = (0.08, -0.08, 0.2, -0.2)
STEP_HOLD_S = 1.5
STEP_AT_M = 25.0  # the step starts at the first tick past this progress and target speed
EDGE_MARGIN_M = 1.0  # compare while both cars are this far inside the track's edge
SECTION_END_M = 390.0


def centre_steer(observation: np.ndarray, names: Sequence[str]) -> float:
    heading = observation[names.index("heading_error_rad")]
    lateral = observation[names.index("lateral_m")]
    return max(-1.0, min(1.0, -(1.5 * heading + 0.08 * lateral)))


def pedals(speed: float, target: float) -> tuple[float, float]:
    """A P speed controller: (accel, brake)."""
    error = target - speed
    return (min(1.0, max(0.0, 0.3 * error + 0.25)), 0.0) if error > -1.0 else (0.0, 0.3)


def step_steer(env: Any, target_mps: float, steer: float) -> dict[str, np.ndarray]:
    """One step steer: time since the step, heading error, lateral offset, wheel angle."""
    names = tuple(env.unwrapped.feature_names)
    observation, info = env.reset(seed=0)
    onset = None
    rows: list[tuple[float, float, float, float]] = []
    for _ in range(3000):
        speed = info["speed_mps"]
        if onset is None and info["progress_m"] >= STEP_AT_M and speed >= target_mps - 0.3:
            onset = info["time_s"]
        accel, brake = pedals(speed, target_mps)
        action = [steer if onset is not None else centre_steer(observation, names), accel, brake]
        observation, _, terminated, truncated, info = env.step(action)
        if onset is not None:
            rows.append(
                (
                    info["time_s"] - onset,
                    observation[names.index("heading_error_rad")],
                    info["lateral_m"],
                    observation[names.index("wheel_angle_rad")],
                )
            )
            if rows[-1][0] >= STEP_HOLD_S:
                break
        if terminated or truncated:
            break
    t, heading, lateral, wheel = (np.array(column) for column in zip(*rows, strict=True))
    return {"t": t, "heading": heading, "lateral": lateral, "wheel": wheel}


def drive_actions(env: TorcsEnv) -> tuple[np.ndarray, np.ndarray]:
    """The scripted driver's drive of the section on TORCS: (start time of each action, the
    actions), one per TORCS tick (20 or 22 ms)."""
    _, info = env.reset(seed=0)
    driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(0))
    driver.reset(info)
    times, actions = [], []
    while True:
        action = np.asarray(driver.act(), dtype=float)
        times.append(info["time_s"])
        actions.append(action)
        _, _, terminated, truncated, info = env.step(action)
        driver.observe(info)
        if terminated or truncated or info["progress_m"] >= SECTION_END_M:
            return np.array(times), np.array(actions)


def replay(env: Any, recorded: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """Recorded actions open loop, each held from its recorded start time (TORCS's ticks are
    20 or 22 ms, the built-in car's 20): progress, heading error, lateral offset; the end."""
    starts, actions = recorded
    names = tuple(env.unwrapped.feature_names)
    observation, info = env.reset(seed=0)
    rows = [(0.0, 0.0, observation[names.index("heading_error_rad")], info["lateral_m"])]
    while info["time_s"] < starts[-1] + 0.019:
        i = max(int(np.searchsorted(starts, info["time_s"] + 1e-6, side="right")) - 1, 0)
        observation, _, terminated, truncated, info = env.step(actions[i])
        rows.append(
            (
                info["time_s"],
                info["progress_m"],
                observation[names.index("heading_error_rad")],
                info["lateral_m"],
            )
        )
        if terminated or truncated:
            break
    t, progress, heading, lateral = (np.array(column) for column in zip(*rows, strict=True))
    return {
        "t": t,
        "progress": progress,
        "heading": heading,
        "lateral": lateral,
        "status": info["status"],
        "section_time_s": info["section_time_s"],
        "end_m": float(progress[-1]),
    }


def rms(values: np.ndarray) -> float:
    return float(math.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def step_errors(reference: list[dict], candidate: list[dict], half_width: float) -> dict:
    """RMS differences of heading, lateral and wheel angle at the reference's times."""
    errors: dict[str, list[np.ndarray]] = {"heading_rad": [], "lateral_m": [], "wheel_rad": []}
    for ref, got in zip(reference, candidate, strict=True):
        inside = np.abs(ref["lateral"]) < half_width - EDGE_MARGIN_M
        t = ref["t"][inside]
        # both hold the step for STEP_HOLD_S, in ticks of 20 (built-in) or 20-22 ms (TORCS):
        # compared where both have samples; a manoeuvre cut short counts as 1 unit off
        ended_early = got["t"][-1] < STEP_HOLD_S - 0.05
        for key, field in (("heading_rad", "heading"), ("lateral_m", "lateral"), ("wheel_rad", "wheel")):  # fmt: skip
            value = np.interp(t, got["t"], got[field])
            if ended_early:
                value[t > got["t"][-1]] += 1.0
            errors[key].append(value - ref[field][inside])
    return {key: rms(np.concatenate(parts)) for key, parts in errors.items()}


def along_section(reference: dict, candidate: dict, half_width: float) -> dict[str, float]:
    """RMS heading and lateral differences at the same progress, while both are on track."""
    end = min(reference["end_m"], candidate["end_m"], SECTION_END_M)
    grid = np.arange(1.0, end, 1.0)
    if not len(grid):
        return {"heading_rad": math.nan, "lateral_m": math.nan}

    def at(trace: dict, field: str) -> np.ndarray:
        order = np.maximum.accumulate(trace["progress"])  # progress is monotone but for noise
        return np.interp(grid, order, trace[field])

    inside = np.abs(at(reference, "lateral")) < half_width
    return {
        "heading_rad": rms((at(candidate, "heading") - at(reference, "heading"))[inside]),
        "lateral_m": rms((at(candidate, "lateral") - at(reference, "lateral"))[inside]),
    }


def builtin_env(params: dict[str, float]) -> TrackDrivingEnv:
    return TrackDrivingEnv(
        end_m=None, terminate_off_track=False, car={**CarParameters().as_dict(), **params}
    )


def manoeuvres(env: Any) -> dict[str, Any]:
    """The step-steer and straight-line manoeuvres on ``env``, which is closed after them."""
    from fit_car import trace  # the longitudinal manoeuvres (same folder)

    try:
        return {
            "steps": [step_steer(env, v, s) for v in STEP_SPEEDS_MPS for s in STEP_STEERS],
            "straight": [trace(env, False), trace(env, True)],
        }
    finally:
        env.close()


def run_builtin(params: dict[str, float], actions: tuple | None = None) -> dict[str, Any]:
    """Every manoeuvre on the built-in car with ``params``."""
    out = manoeuvres(builtin_env(params))
    if actions is not None:
        section = TrackDrivingEnv(start_m=0.0, end_m=SECTION_END_M, car={**CarParameters().as_dict(), **params})  # fmt: skip
        try:
            out["drive"] = replay(section, actions)
        finally:
            section.close()
    return out


def run_torcs() -> dict[str, Any]:
    """Every manoeuvre on TORCS, and the scripted driver's actions on the section."""
    out = manoeuvres(TorcsEnv(end_m=None, laps=1, terminate_off_track=False))
    section = TorcsEnv(start_m=0.0, end_m=SECTION_END_M)
    try:
        out["actions"] = drive_actions(section)
        out["drive"] = replay(section, out["actions"])
    finally:
        section.close()
    return out


def errors_of(torcs: dict, builtin: dict, half_width: float) -> dict[str, float]:
    from fit_car import error as speed_error

    return {
        "speed_mps": speed_error(torcs["straight"], builtin["straight"]),
        **step_errors(torcs["steps"], builtin["steps"], half_width),
    }


def cost(errors: dict[str, float]) -> float:
    return sum((errors[key] / scale) ** 2 for key, scale in SCALES.items())


def nelder_mead(
    objective: Callable[[dict[str, float]], float],
    base: dict[str, float],
    names: Sequence[str],
    maxfev: int,
) -> tuple[dict[str, float], int]:
    """Nelder-Mead on the log-scales of ``names`` from ``base``; the best parameters found."""
    start = np.array([base[name] for name in names], dtype=float)

    def params_of(log_scale: np.ndarray) -> dict[str, float]:
        return {**base, **dict(zip(names, start * np.exp(log_scale), strict=True))}

    def wrapped(log_scale: np.ndarray) -> float:
        try:
            return objective(params_of(log_scale))
        except Exception:  # noqa: BLE001 - a parameter set the built-in car refuses
            return 1e9

    simplex = np.vstack([np.zeros(len(names)), 0.3 * np.eye(len(names))])
    result = minimize(wrapped, np.zeros(len(names)), method="Nelder-Mead",
                      options={"initial_simplex": simplex, "xatol": 0.01, "fatol": 0.01,
                               "maxfev": maxfev})  # fmt: skip
    return params_of(result.x), int(result.nfev)


def fit(torcs: dict, half_width: float, maxfev: int) -> tuple[dict[str, float], int]:
    """Two stages: the steering from the wheel angle, then grip, tyre and yaw from everything
    (the steering and fit_car.py's engine and brakes kept)."""
    base = {**CarParameters().as_dict(), **LONGITUDINAL}
    base = {name: base[name] for name in FITTED}

    def wheel_only(params: dict[str, float]) -> float:
        errors = step_errors(torcs["steps"], run_builtin(params)["steps"], half_width)
        return (errors["wheel_rad"] / SCALES["wheel_rad"]) ** 2

    def everything(params: dict[str, float]) -> float:
        return cost(errors_of(torcs, run_builtin(params), half_width))

    steered, first = nelder_mead(wheel_only, base, STEERING, maxfev // 4)
    fitted, second = nelder_mead(everything, steered, DYNAMICS, maxfev - first)
    return fitted, first + second


def figure(path: Path, torcs: dict, cases: dict[str, dict], steps: dict[str, list]) -> None:
    """The check along the section and one step steer, TORCS against the built-in cars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 9))
    styles = {"TORCS": "k-", "built-in default": "C3--", "built-in fitted": "C0-"}
    traces = {"TORCS": torcs["drive"], **{k: v["drive"] for k, v in cases.items()}}
    for label, trace in traces.items():
        axes[0].plot(trace["progress"], np.degrees(trace["heading"]), styles[label], label=label)
        axes[1].plot(trace["progress"], trace["lateral"], styles[label], label=label)
    axes[0].set_ylabel("heading error (deg)")
    axes[1].set_ylabel("lateral offset (m, + left)")
    axes[1].set_xlabel("progress along the section (m): the scripted driver's TORCS actions")
    for y in (-10, 10):
        axes[1].axhline(y, color="grey", lw=0.5)
    k = STEP_STEERS.index(0.2) + len(STEP_STEERS) * STEP_SPEEDS_MPS.index(20.0)
    step_traces = {"TORCS": torcs["steps"][k], **{name: v[k] for name, v in steps.items()}}
    for label, trace in step_traces.items():
        axes[2].plot(trace["t"], trace["lateral"], styles[label], label=label)
    axes[2].set_xlabel("time since the step steer 0.2 at 20 m/s (s)")
    axes[2].set_ylabel("lateral offset (m)")
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(name: str, errors: dict[str, float], section: dict[str, float], drive: dict) -> str:
    ended = (
        f"finished in {drive['section_time_s']:.3f} s"
        if drive["section_time_s"] is not None
        else f"{drive['status']} at {drive['end_m']:.0f} m"
    )
    return (
        f"{name:17s} speed {errors['speed_mps']:5.2f} m/s  step heading "
        f"{math.degrees(errors['heading_rad']):5.2f} deg  step lateral {errors['lateral_m']:5.2f} m"
        f"  wheel {math.degrees(errors['wheel_rad']):5.2f} deg | along the section: heading "
        f"{math.degrees(section['heading_rad']):5.2f} deg, lateral {section['lateral_m']:5.2f} m;"
        f" {ended}"
    )


def main(argv: Sequence[str] | None = None, say: Callable[[str], None] = print) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--maxfev", type=int, default=200)
    args = parser.parse_args(argv)
    torcs = run_torcs()
    half_width = TrackDrivingEnv(end_m=None).track.half_width_m
    fitted, evaluations = fit(torcs, half_width, args.maxfev)
    cases = {
        "built-in default": run_builtin({}, torcs["actions"]),
        "built-in fitted": run_builtin(fitted, torcs["actions"]),
    }
    default = CarParameters().as_dict()
    say("parameter            default     fitted")
    for name in FITTED:
        say(f"{name:20s} {default[name]:9.4g} {fitted[name]:10.4g}")
    say(f"({evaluations} evaluations; RMS differences from TORCS:)")
    rows = {}
    for name, case in cases.items():
        errors = errors_of(torcs, case, half_width)
        section = along_section(torcs["drive"], case["drive"], half_width)
        rows[name] = {"errors": errors, "along_section": section, "end_m": case["drive"]["end_m"],
                      "status": case["drive"]["status"],
                      "section_time_s": case["drive"]["section_time_s"]}  # fmt: skip
        say(report(name, errors, section, case["drive"]))
    drive = torcs["drive"]
    say(f"TORCS: the scripted driver's actions {drive['status']} at {drive['end_m']:.0f} m"
        + (f" in {drive['section_time_s']:.3f} s" if drive["section_time_s"] else ""))  # fmt: skip
    if args.figure:
        figure(args.figure, torcs, cases, {k: v["steps"] for k, v in cases.items()})
        say(f"figure: {args.figure}")
    if args.out:
        payload = {"fitted": fitted, "default": {k: default[k] for k in FITTED}, "rows": rows,
                   "torcs_drive": {"end_m": drive["end_m"], "status": drive["status"],
                                   "section_time_s": drive["section_time_s"]}}  # fmt: skip
        args.out.write_text(json.dumps(payload, indent=2))
        say(f"numbers: {args.out}")


if __name__ == "__main__":
    main()
