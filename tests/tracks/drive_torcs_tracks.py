"""Drive the default scripted driver on every installed TORCS track (docs/tracks.md's survey).

    python tests/tracks/drive_torcs_tracks.py [--races 3] [--laps 1] [track ...]

Per track: how many races (no retries) left the track and where, the mean time to finish, and
how many ticks the driver's look-ahead limit braked. Races use the demonstrator's race seeds
(demo seed 0), so race ``i`` is the demonstration's race ``i`` first attempt.
"""

from __future__ import annotations

import argparse

import numpy as np

from macrolab import registry
from macrolab.demonstrations.demonstrators import race_seed
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver
from macrolab.tracks.torcs_xml import torcs_track_files


def main() -> None:
    """Print one line per track."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("tracks", nargs="*", help="track names (default: e_track_5 + TORCS's)")
    parser.add_argument("--races", type=int, default=3)
    parser.add_argument("--laps", type=int, default=1)
    args = parser.parse_args()
    names = args.tracks or ["e_track_5", *sorted(torcs_track_files())]
    for name in names:
        env = registry.build(
            "simulator",
            {"name": "track_driving", "track": name, "laps": args.laps, "end_m": None},
        )
        fails, times, limit_ticks = [], [], 0
        for race in range(args.races):
            seed = race_seed(0, race, 0)
            driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(seed))
            _, info = env.reset(seed=seed % (2**31))
            driver.reset(info)
            tick = 0
            while tick < 1200 * 1000 // 20:  # at most 20 minutes
                _, _, terminated, truncated, info = env.step(driver.act())
                driver.observe(info)
                if terminated or truncated:
                    break
                tick += 1
            limit_ticks += driver.limit_ticks
            if info.get("off_track") or not info.get("finished"):
                fails.append(f"{info.get('progress_m', 0.0):.0f}m")
            else:
                times.append(tick * 0.02)
        length = env.unwrapped.track.length_m
        mean = f"{np.mean(times):.1f}" if times else "nan"
        print(
            f"{name:14s} limit_ticks {limit_ticks} L={length:6.0f} fails "
            f"{len(fails)}/{args.races} {fails} mean {mean}s",
            flush=True,
        )
        env.close()


if __name__ == "__main__":
    main()
