"""TORCS-in-the-loop benchmark: tick rate, section episodes, restarts, leaks, determinism, laps.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/bench_torcs.py [--ticks 5000]
        [--episodes 50] [--restarts 1000] [--laps 10] [--pin]

Prints, measured in this run (the machine is shared and noisy, so every speed is printed with
its peer measured in the same run):

1. decision ticks/s of one TORCS instance, driven (a) by a plain SCR client loop (raw UDP,
   SCR strings, a P controller), (b) through ``TorcsEnv.step`` on SCR strings and (c) through
   ``TorcsEnv.step`` on the binary wire (the default), with the same controller, interleaved
   ``--rounds`` times (best of each), with the CPU per tick of the client and of TORCS (from
   /proc: what one core of their own would allow, whatever the load); the issue's target is
   >= 1,500 ticks/s;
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
from macrolab_torcs.process import WIRE_ENV, TorcsProcess

SCR_ACTION = b"(accel %.4f)(brake 0)(gear %d)(steer %.4f)(clutch 0)(focus 0)(meta 0)"


def controller(yaw_error: float, to_middle: float) -> float:
    """A P controller on the centreline: the same policy for both loops."""
    return max(-1.0, min(1.0, -(1.5 * yaw_error + 0.08 * to_middle)))


def cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a process has used, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Rate:
    """Ticks/s of one loop and the CPU per tick of this process and of its TORCS."""

    def __init__(self, ticks: int, wall: float, python_cpu: float, torcs_cpu: float) -> None:
        self.per_s = ticks / wall
        self.python_us = python_cpu / ticks * 1e6
        self.torcs_us = torcs_cpu / ticks * 1e6

    @property
    def one_core_per_s(self) -> float:
        """Ticks/s both processes could reach on one core of their own (CPU-bound)."""
        return 1e6 / (self.python_us + self.torcs_us)

    def __str__(self) -> str:
        return (
            f"{self.per_s:7,.0f} ticks/s (CPU per tick: client {self.python_us:5.0f} us + "
            f"TORCS {self.torcs_us:5.0f} us -> {self.one_core_per_s:6,.0f} ticks/s on one "
            "free core)"
        )


def timed(loop, pid: int, ticks: int) -> Rate:
    cpu0, torcs0, started = time.process_time(), cpu_s(pid), time.perf_counter()
    loop(ticks)
    wall = time.perf_counter() - started
    return Rate(ticks, wall, time.process_time() - cpu0, cpu_s(pid) - torcs0)


def plain_scr_loop(ticks: int) -> Rate:
    """A bare SCR client: SCR strings over UDP, gear by rpm, no env."""
    torcs = TorcsProcess("e-track-5", binary=False)
    try:
        torcs.start()
        sock, server = torcs.sock, torcs.server
        assert sock is not None and server is not None and torcs.pid is not None
        sock.settimeout(10)
        state = {"message": torcs.last_message, "gear": 1}

        def loop(count: int) -> None:
            message, gear = state["message"], state["gear"]
            for _ in range(count):
                fields = dict(
                    part.split(" ", 1) for part in message.decode().strip("()").split(")(")
                )
                yaw = -float(fields["angle"])
                to_middle = float(fields["trackPos"]) * 10.0
                rpm = float(fields["rpm"])
                gear = min(gear + 1, 6) if rpm > 8000 else max(gear - 1, 1) if rpm < 3500 else gear
                sock.sendto(SCR_ACTION % (0.4, gear, controller(yaw, to_middle)), server)
                message, _ = sock.recvfrom(65536)
                if float(fields["distRaced"]) > 3000:
                    sock.sendto(b"(meta 1)", server)
                    message, _ = sock.recvfrom(65536)
            state.update(message=message, gear=gear)

        loop(200)  # warm up
        return timed(loop, torcs.pid, ticks)
    finally:
        torcs.close()


def env_loop(ticks: int, wire: str) -> Rate:
    """Ticks/s through TorcsEnv.step with the same controller, on ``wire`` (binary, text)."""
    previous = os.environ.get(WIRE_ENV)
    os.environ[WIRE_ENV] = wire
    env = TorcsEnv(laps=2, terminate_off_track=False)
    try:
        observation, _ = env.reset(seed=0)
        assert env.torcs is not None and env.torcs.pid is not None
        names = env.feature_names
        i_yaw, i_lat = names.index("heading_error_rad"), names.index("lateral_m")
        state = {"observation": observation}

        def loop(count: int) -> None:
            observation = state["observation"]
            for _ in range(count):
                action = [controller(observation[i_yaw], observation[i_lat]), 0.4, 0.0]
                observation, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    observation, _ = env.reset()
            state["observation"] = observation

        loop(200)
        return timed(loop, env.torcs.pid, ticks)
    finally:
        env.close()
        if previous is None:
            os.environ.pop(WIRE_ENV, None)
        else:
            os.environ[WIRE_ENV] = previous


def throughput(ticks: int, rounds: int) -> dict[str, Rate]:
    """Each loop ``rounds`` times, interleaved (the load changes); the best round of each."""
    loops = {
        "plain SCR loop (SCR strings, no env)": plain_scr_loop,
        "TorcsEnv.step, SCR strings (the earlier wire)": lambda n: env_loop(n, "text"),
        "TorcsEnv.step, binary wire (the default)": lambda n: env_loop(n, "binary"),
    }
    best: dict[str, Rate] = {}
    for _ in range(rounds):
        for name, loop in loops.items():
            rate = loop(ticks)
            if name not in best or rate.per_s > best[name].per_s:
                best[name] = rate
    return best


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
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--only-throughput", action="store_true", help="part 1 only")
    parser.add_argument("--pin", action="store_true", help="pin this process and TORCS to one core")
    args = parser.parse_args()
    if args.pin:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"cores: {sorted(os.sched_getaffinity(0))}, load average: {os.getloadavg()[0]:.1f}")

    rates = throughput(args.ticks, args.rounds)
    plain = next(iter(rates.values()))
    print(f"1. decision ticks/s per TORCS, best of {args.rounds} interleaved rounds:")
    for name, rate in rates.items():
        print(f"   {name:46s} {rate}")
    through_env = rates["TorcsEnv.step, binary wire (the default)"]
    print(
        f"   env (binary) / plain SCR loop: {through_env.per_s / plain.per_s:.2f} measured, "
        f"{through_env.one_core_per_s / plain.one_core_per_s:.2f} on one free core; vs the "
        f"1,500 target: {through_env.per_s / 1500:.2f}x measured, "
        f"{through_env.one_core_per_s / 1500:.2f}x on one free core; load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    if args.only_throughput:
        return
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
