"""TORCS-in-the-loop benchmark: tick rate, section episodes, restarts, leaks, determinism, laps.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/bench_torcs.py [--ticks 5000]
        [--episodes 50] [--restarts 1000] [--laps 10] [--pin]

Prints, measured in this run (the machine is shared and noisy, so every speed is printed with
its peer measured in the same run):

1. decision ticks/s of one TORCS instance, driven (a) by a plain SCR client loop (raw UDP,
   SCR strings, a P controller) and (b) through ``TorcsEnv.step`` with the same controller; the
   ratio (b)/(a) is the env's own cost; the issue's target is >= 1,500 ticks/s;
2. section episodes (the paper's: start line to 390 m, standing start) driven by the scripted
   driver: wall time each, and minutes of TORCS per 1,000 such episodes;
3. restarts: ``--restarts`` in-process restarts timed one by one (target <= 50 ms), with the
   torcs-bin processes, UDP ports and TORCS's resident memory before and after;
4. determinism: one macro sequence driven three times (twice in one TORCS, once in a fresh
   one): the largest difference of the end positions;
5. the scripted driver's lap of E-Track 5 over seeds 0..laps-1 (the band the tests use).

``--pin`` pins this process, and so the TORCS it starts (affinity is inherited), to one core.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver

from macrolab_torcs.env import TorcsEnv
from macrolab_torcs.leaks import torcs_pids, udp_port_open
from macrolab_torcs.process import TorcsProcess

SCR_ACTION = b"(accel %.4f)(brake 0)(gear %d)(steer %.4f)(clutch 0)(focus 0)(meta 0)"


def controller(yaw_error: float, to_middle: float) -> float:
    """A P controller on the centreline: the same policy for both loops."""
    return max(-1.0, min(1.0, -(1.5 * yaw_error + 0.08 * to_middle)))


def plain_scr_loop(ticks: int) -> float:
    """Ticks/s of a bare SCR client: SCR strings over UDP, gear by rpm, no env."""
    torcs = TorcsProcess("e-track-5")
    try:
        torcs.start()
        sock, server = torcs.sock, torcs.server
        assert sock is not None and server is not None
        sock.settimeout(10)
        message = torcs.last_message
        gear = 1
        started = time.perf_counter()
        for _ in range(ticks):
            fields = dict(part.split(" ", 1) for part in message.decode().strip("()").split(")("))
            yaw = -float(fields["angle"])
            to_middle = float(fields["trackPos"]) * 10.0
            rpm = float(fields["rpm"])
            gear = min(gear + 1, 6) if rpm > 8000 else max(gear - 1, 1) if rpm < 3500 else gear
            sock.sendto(SCR_ACTION % (0.4, gear, controller(yaw, to_middle)), server)
            message, _ = sock.recvfrom(65536)
            if float(fields["distRaced"]) > 3000:
                sock.sendto(b"(meta 1)", server)
                message, _ = sock.recvfrom(65536)
        return ticks / (time.perf_counter() - started)
    finally:
        torcs.close()


def env_loop(ticks: int) -> float:
    """Ticks/s through TorcsEnv.step with the same controller."""
    env = TorcsEnv(laps=2, terminate_off_track=False)
    try:
        observation, _ = env.reset(seed=0)
        names = env.feature_names
        i_yaw, i_lat = names.index("heading_error_rad"), names.index("lateral_m")
        started = time.perf_counter()
        for _ in range(ticks):
            action = [controller(observation[i_yaw], observation[i_lat]), 0.4, 0.0]
            observation, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                observation, _ = env.reset()
        return ticks / (time.perf_counter() - started)
    finally:
        env.close()


def section_episodes(episodes: int) -> tuple[float, float, int]:
    """(wall s per episode, game s per episode, finished) for the paper's section."""
    env = TorcsEnv(start_m=0.0, end_m=390.0)
    try:
        env.reset(seed=0)  # the process start is not an episode
        walls, games, finished = [], [], 0
        for episode in range(episodes):
            started = time.perf_counter()
            _, info = env.reset(seed=episode)
            driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(episode))
            driver.reset(info)
            while True:
                _, _, terminated, truncated, info = env.step(driver.act())
                driver.observe(info)
                if terminated or truncated:
                    break
            walls.append(time.perf_counter() - started)
            games.append(info["time_s"])
            finished += bool(info["finished"])
        return statistics.mean(walls), statistics.mean(games), finished
    finally:
        env.close()


def resident_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def restarts(count: int) -> dict[str, float]:
    before_pids = torcs_pids()
    torcs = TorcsProcess("e-track-5")
    times = []
    try:
        torcs.start()
        pid = torcs.pid
        assert pid is not None
        client_port = torcs.sock.getsockname()[1]  # type: ignore[union-attr]
        server_port = torcs.server[1]  # type: ignore[index]
        for _ in range(20):
            torcs.step(0.0, 1.0, 0.0)
        memory_start = resident_kb(pid)
        for i in range(count):
            for _ in range(5):
                torcs.step(0.0, 1.0, 0.0)
            started = time.perf_counter()
            torcs.restart()
            times.append(time.perf_counter() - started)
            if i == min(50, count - 1):
                memory_early = resident_kb(pid)
        memory_end = resident_kb(pid)
    finally:
        torcs.close()
    time.sleep(0.2)
    ms = np.array(times) * 1000
    return {
        "mean_ms": float(ms.mean()),
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
        "rss_start_kb": memory_start,
        "rss_after_50_kb": memory_early,
        "rss_end_kb": memory_end,
        "left_processes": len(torcs_pids() - before_pids),
        "ports_open": int(udp_port_open(client_port)) + int(udp_port_open(server_port)),
    }


MACROS = [(0.0, 1.0, 0.0, 120), (0.15, 0.6, 0.0, 40), (-0.1, 0.0, 0.8, 25), (0.3, 1.0, 0.0, 60)]


def determinism() -> float:
    def drive(env: TorcsEnv) -> np.ndarray:
        _, info = env.reset(seed=0)
        for steer, accel, brake, ticks in MACROS:
            for _ in range(ticks):
                _, _, _, _, info = env.step([steer, accel, brake])
        return np.array([info["torcs_x"], info["torcs_y"], info["progress_m"], info["time_s"]])

    one, two = TorcsEnv(terminate_off_track=False), TorcsEnv(terminate_off_track=False)
    try:
        a, b, c = drive(one), drive(one), drive(two)
    finally:
        one.close()
        two.close()
    return float(max(np.abs(a - b).max(), np.abs(a - c).max()))


def laps(count: int) -> list[float]:
    env = TorcsEnv(laps=1)
    times = []
    try:
        for seed in range(count):
            _, info = env.reset(seed=seed)
            driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(seed))
            driver.reset(info)
            while True:
                _, _, terminated, truncated, info = env.step(driver.act())
                driver.observe(info)
                if terminated or truncated:
                    break
            times.append(info["lap_times_s"][0] if info["finished"] else math.nan)
    finally:
        env.close()
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--restarts", type=int, default=1000)
    parser.add_argument("--laps", type=int, default=10)
    parser.add_argument("--pin", action="store_true", help="pin this process and TORCS to one core")
    args = parser.parse_args()
    if args.pin:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"cores: {sorted(os.sched_getaffinity(0))}, load average: {os.getloadavg()[0]:.1f}")

    plain = plain_scr_loop(args.ticks)
    through_env = env_loop(args.ticks)
    print(
        f"1. ticks/s per TORCS: plain SCR loop {plain:,.0f}, TorcsEnv.step {through_env:,.0f} "
        f"(env/plain {through_env / plain:.2f}; env vs the 1,500 target {through_env / 1500:.2f}x)"
    )
    wall, game, finished = section_episodes(args.episodes)
    print(
        f"2. section 0-390 m, scripted driver, {args.episodes} episodes ({finished} finished): "
        f"{wall * 1000:.0f} ms wall for {game:.1f} s of TORCS each -> "
        f"{wall * 1000 / 60:.1f} min of TORCS per 1,000 episodes "
        f"({game / wall:.0f}x real time)"
    )
    r = restarts(args.restarts)
    print(
        f"3. {args.restarts} restarts: mean {r['mean_ms']:.1f} ms, p50 {r['p50_ms']:.1f}, p99 "
        f"{r['p99_ms']:.1f}, max {r['max_ms']:.1f} (mean vs the 50 ms target "
        f"{r['mean_ms'] / 50:.2f}); TORCS RSS {r['rss_start_kb']} kB -> "
        f"{r['rss_after_50_kb']} kB after 50 -> {r['rss_end_kb']} kB; "
        f"processes left {r['left_processes']}, ports still bound {r['ports_open']}"
    )
    print(f"4. same macro sequence x3 (restart, fresh TORCS): max |difference| {determinism():g}")
    if args.laps:
        lap_times = laps(args.laps)
        done = [t for t in lap_times if not math.isnan(t)]
        print(
            f"5. scripted lap of E-Track 5, seeds 0-{args.laps - 1}: {len(done)}/{args.laps} "
            f"finished, {min(done):.2f}-{max(done):.2f} s (mean {statistics.mean(done):.2f}): "
            + " ".join(f"{t:.2f}" for t in lap_times)
        )


if __name__ == "__main__":
    main()
