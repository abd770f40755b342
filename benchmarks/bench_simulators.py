"""Benchmark of the simulators, with highway-env's racetrack-v0 as the baseline in the same run.

    .venv/bin/python benchmarks/bench_simulators.py              # default run, under a minute
    .venv/bin/python benchmarks/bench_simulators.py --seconds 5  # longer timing windows
    .venv/bin/python benchmarks/bench_simulators.py --against main  # this code vs. a commit's

Measures, each for about ``--seconds`` of this process's CPU time after a warm-up (CPU time, not
wall time, so other work on a shared machine does not count against a figure; every figure is
single-threaded, so it is also the rate on one core):

1. baseline: highway-env ``racetrack-v0`` as its authors configure it, with a Kinematics
   observation, no other vehicles and ContinuousAction (longitudinal + lateral), through
   ``env.step()``; steps per second (its default policy step is 0.2 s of driving);
2. the built-in simulator (``track_driving``, E-Track 5) through ``env.step()``: one 20 ms tick
   per step, steps per second and the ratio to the baseline;
3. the built-in simulator's compiled path: ``step_tick`` + ``observe`` with a line-following
   driver inside one ``@njit`` loop on one core (numba compilation excluded), ticks per second;
4. ``pymunk`` and ``highway_racetrack`` (our adapter) through ``env.step()`` if registered.

A random but fixed action sequence drives the Env benchmarks; episodes that end are reset.

``--against REV`` measures the simulators' ``env.step()`` rates and the compiled path of this
checkout and of git revision ``REV`` (its ``src/`` extracted to a temporary folder and put first
on ``PYTHONPATH``) in the same run, alternating the two ``--rounds`` times in subprocesses, and
prints each figure's best rate and the ratio now / then, with the load average.
``--same-episodes REV`` drives each simulator, plain and with each kind of noise, through the
same seeded episodes in this checkout and in ``REV`` and prints how far the observations, and
on how many ticks the rewards and positions, differ (0 and 0: the same episodes).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from macrolab import registry  # noqa: E402
from macrolab.errors import UnknownComponentError  # noqa: E402
from macrolab.simulators.track_driving import compiled as sim  # noqa: E402
from macrolab.simulators.track_driving.env import TrackDrivingEnv  # noqa: E402


def steps_per_second(env: gym.Env, actions: np.ndarray, seconds: float) -> float:
    """env.step() calls per second over about ``seconds``, resetting finished episodes."""
    env.reset(seed=0)
    for action in actions[:50]:  # warm-up (compilation, caches)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    env.reset(seed=0)
    steps = 0
    start = time.process_time()
    while time.process_time() - start < seconds:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            steps += 1
            if terminated or truncated:
                env.reset()
    return steps / (time.process_time() - start)


def env_actions(n: int, low: np.ndarray, high: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Smooth random actions inside the box (held for 10 steps each), float32."""
    raw = rng.uniform(low, high, size=(n // 10 + 1, len(low)))
    return np.repeat(raw, 10, axis=0)[:n].astype(np.float32)


@njit(cache=True)
def compiled_drive(n_ticks, segments, info, car, course, out):
    """A line-following driver on the compiled path; returns finished sections."""
    state = np.zeros(sim.N_STATE)
    sim.reset(state, segments, info, course, 0.0, 20.0, 0.0, 0.0)
    finished = 0
    for _ in range(n_ticks):
        sim.observe(state, segments, info, course, out)
        steer = out[sim.F_CURVATURE] * 7.1 - 0.08 * out[sim.F_LATERAL_M] - out[sim.F_HEADING_ERROR]
        error = 28.0 - out[sim.F_SPEED]
        accel = min(max(0.5 * error, 0.0), 1.0)
        brake = min(max(-0.5 * error, 0.0), 1.0)
        status = sim.step_tick(state, steer, accel, brake, segments, info, car, course)
        if status != sim.RUNNING:
            finished += status == sim.FINISHED
            sim.reset(state, segments, info, course, 0.0, 20.0, 0.0, 0.0)
    return finished


def compiled_ticks_per_second(seconds: float) -> tuple[float, int]:
    """Ticks per second of the compiled path (one core), and laps finished meanwhile."""
    env = TrackDrivingEnv()
    segments, info, car, course = env.compiled_arrays()
    out = np.zeros(len(env.feature_names))
    compiled_drive(1000, segments, info, car, course, out)  # compile / load the cache
    n = 200_000
    start = time.process_time()
    compiled_drive(n, segments, info, car, course, out)
    per_tick = (time.process_time() - start) / n
    n = max(int(seconds / per_tick), n)
    start = time.process_time()
    finished = compiled_drive(n, segments, info, car, course, out)
    return n / (time.process_time() - start), int(finished)


def racetrack_baseline() -> gym.Env:
    """highway-env's racetrack-v0: Kinematics observation, no traffic, continuous control."""
    import highway_env  # noqa: F401  (registers the highway-env environments)

    config = {
        "observation": {"type": "Kinematics"},
        "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": True},
        "other_vehicles": 0,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gym.make("racetrack-v0", config=config)


def rates(seconds: float) -> dict[str, float]:
    """The figures ``--against`` compares: env.step() rates and the compiled path's ticks/s."""
    rng = np.random.default_rng(0)
    figures = {"compiled step+observe": compiled_ticks_per_second(seconds)[0]}
    actions = env_actions(2000, np.array([-1.0, 0, 0]), np.ones(3), rng)
    actions[:, 0] *= 0.1  # mostly on the track
    for name in ("track_driving", "pymunk", "highway_racetrack"):
        config = {"name": name, "start_speed_mps": 20.0 if name == "track_driving" else 0.0}
        env = registry.build("simulator", config)
        figures[f"{name} env.step()"] = steps_per_second(env, actions, seconds)
        env.close()
    return figures


@contextlib.contextmanager
def trees(revision: str) -> Iterator[dict[str, str]]:
    """``{"then": revision's src/, "now": this checkout's src/}`` (the revision's extracted to a
    temporary folder while the block runs)."""
    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory(prefix="bench-simulators-") as folder:
        archive = subprocess.run(
            ["git", "-C", str(root), "archive", revision, "src"], capture_output=True, check=True
        ).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(folder, filter="data")
        yield {"then": str(Path(folder) / "src"), "now": str(root / "src")}


def run_in(tree: str, *arguments: str) -> Any:
    """This script's JSON output for ``arguments``, run with ``tree`` first on PYTHONPATH."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([tree, os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, __file__, *arguments], capture_output=True, text=True, check=True, env=env
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def load_line() -> str:
    load = os.getloadavg()
    return f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"


def against(revision: str, seconds: float, rounds: int) -> None:
    """This checkout's figures against ``revision``'s, alternating, in one run."""
    best: dict[str, dict[str, float]] = {"then": {}, "now": {}}
    with trees(revision) as folders:
        for _ in range(rounds):
            for label, tree in folders.items():
                for key, value in run_in(tree, "--rates-json", "--seconds", str(seconds)).items():
                    best[label][key] = max(best[label].get(key, 0.0), value)
    print(
        f"simulators now vs. {revision} ({rounds} alternating rounds, {seconds:g} s CPU per "
        f"figure, best round; {load_line()})"
    )
    for key, now in best["now"].items():
        then = best["then"][key]
        print(
            f"  {key:<32} then {then:>12,.0f}/s   now {now:>12,.0f}/s   now/then {now / then:5.3f}"
        )


#: Configs ``--same-episodes`` drives: each simulator plain and with every kind of noise.
NOISE = {
    "action_noise_std": {"steer": 0.05, "accel": 0.02},
    "observation_noise_std": {"lateral_m": 0.1, "speed_mps": 0.2},
    "start_noise_std": {"lateral_m": 0.3, "speed_mps": 0.5, "heading_rad": 0.02},
}
EPISODE_CASES = {
    f"{name}{label}": {"name": name, **extra}
    for name in ("track_driving", "pymunk", "highway_racetrack")
    for label, extra in (
        ("", {}),
        (" +action noise", {"action_noise_std": NOISE["action_noise_std"]}),
        (" +start noise", {"start_noise_std": NOISE["start_noise_std"]}),
        (" +all noise", NOISE),
    )
}


def episodes_json() -> dict[str, list]:
    """300 ticks of fixed random driving after ``reset(seed=0)``, ``(1)``, ``()`` per case."""
    actions = env_actions(
        300, np.array([-0.3, 0.3, 0.0]), np.array([0.3, 1.0, 0.0]), np.random.default_rng(5)
    )
    out: dict[str, list] = {}
    for key, config in EPISODE_CASES.items():
        env = registry.build("simulator", config)
        rows = []
        for seed in (0, 1, None):
            observation, info = env.reset(seed=seed)
            rows.append([observation.tolist(), 0.0, info["x"], info["y"], info["progress_m"]])
            for action in actions:
                observation, reward, terminated, truncated, info = env.step(action)
                rows.append(
                    [observation.tolist(), reward, info["x"], info["y"], info["progress_m"]]
                )
                if terminated or truncated:
                    break
        out[key] = rows
        env.close()
    return out


def same_episodes(revision: str) -> None:
    """Whether this checkout drives the episodes ``revision`` drove, seed for seed."""
    with trees(revision) as folders:
        runs = {label: run_in(tree, "--episodes-json") for label, tree in folders.items()}
    print(f"episodes now vs. {revision} (300 ticks x 3 resets per case; {load_line()})")
    for key, then in runs["then"].items():
        now = runs["now"][key]
        obs = max(
            float(np.max(np.abs(np.subtract(a[0], b[0])))) for a, b in zip(then, now, strict=True)
        )
        rest = sum(a[1:] != b[1:] for a, b in zip(then, now, strict=True))
        print(
            f"  {key:<36} ticks {len(now):4d}   max |observation change| {obs:.3g}   "
            f"ticks with another reward/x/y/progress {rest}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="CPU seconds per figure")
    parser.add_argument("--against", metavar="REV", help="compare with git revision REV")
    parser.add_argument("--rounds", type=int, default=3, help="alternations with --against")
    parser.add_argument(
        "--same-episodes", metavar="REV", help="compare episodes, seed for seed, with REV"
    )
    parser.add_argument("--rates-json", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--episodes-json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.rates_json or args.episodes_json:
        print(json.dumps(rates(args.seconds) if args.rates_json else episodes_json()))
        return
    if args.same_episodes:
        same_episodes(args.same_episodes)
        return
    if args.against:
        against(args.against, args.seconds, args.rounds)
        return
    rng = np.random.default_rng(0)
    print(
        f"simulator benchmark ({args.seconds:g} s CPU per figure, rates per CPU-second, one core)"
    )

    baseline_env = racetrack_baseline()
    space = baseline_env.action_space
    baseline = steps_per_second(
        baseline_env, env_actions(500, space.low, space.high, rng), args.seconds
    )
    print(f"  highway-env racetrack-v0 env.step()      {baseline:>12,.0f} steps/s   (baseline)")

    ours = TrackDrivingEnv(start_speed_mps=20.0)
    low, high = ours.action_space.low, ours.action_space.high
    actions = env_actions(2000, low, high, rng)
    actions[:, 0] *= 0.1  # mostly on the track
    built_in = steps_per_second(ours, actions, args.seconds)
    print(
        f"  track_driving env.step()                 {built_in:>12,.0f} steps/s   "
        f"{built_in / baseline:6.1f}x baseline"
    )

    policy_s = 1.0 / baseline_env.unwrapped.config["policy_frequency"]
    print(
        f"    per simulated second: racetrack-v0 {baseline * policy_s:,.0f} s/s "
        f"({policy_s:g} s per step), track_driving {built_in * 0.02:,.0f} s/s (0.02 s per step): "
        f"{built_in * 0.02 / (baseline * policy_s):.1f}x"
    )

    ticks, laps = compiled_ticks_per_second(args.seconds)
    print(
        f"  track_driving compiled step+observe      {ticks:>12,.0f} ticks/s   "
        f"{ticks / baseline:6.0f}x baseline, {ticks / built_in:5.0f}x env.step() "
        f"({laps} laps driven)"
    )

    for name in ("pymunk", "highway_racetrack"):
        try:
            registry.get("simulator", name)
        except UnknownComponentError:
            print(f"  {name:<40} (not registered)")
            continue
        env = registry.build("simulator", {"name": name})
        rate = steps_per_second(env, actions, args.seconds)
        print(
            f"  {name + ' env.step()':<40} {rate:>12,.0f} steps/s   "
            f"{rate / baseline:6.1f}x baseline, track_driving is {built_in / rate:.1f}x faster"
        )
        env.close()


if __name__ == "__main__":
    main()
