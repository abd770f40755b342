"""Drive the default scripted driver on TORCS's tracks (docs/tracks.md's tables).

    python tests/tracks/drive_torcs_tracks.py [--races 3] [--laps 1] [--csv out.csv]
        [--before old.csv] [--jobs 2] [--max-race-s 1200] [track ...]

Per track: how many races (no retries) left the track and where, the mean time to finish, and
how many ticks the driver's look-ahead limit braked. Races use the demonstrator's race seeds
(demo seed 0), so race ``i`` is the demonstration's race ``i`` first attempt: with
``--races 10 --laps 2`` a track with no race off is one whose demonstration discards nothing.
``--csv`` also writes the table (the committed ``driver_*.csv`` files beside this script);
``--before`` adds a ``before`` column, the ``off`` of each track in an earlier table (the
committed one, read before it is overwritten); ``--jobs`` drives that many tracks at a time.
A race that does not finish in ``--max-race-s`` (20 min; spring's 2 laps take 28) counts as a
failure too, marked ``not finished in ... s`` in ``where`` (the demonstrator's own limit is its
``max_race_s``).
"""

from __future__ import annotations

import argparse
import csv
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from macrolab import registry
from macrolab.demonstrations.demonstrators import race_seed
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver
from macrolab.tracks.torcs_xml import torcs_track_files

COLUMNS = ("track", "length_m", "races", "laps", "off", "where", "mean_s", "limit_ticks")


def _drive_one(job: tuple[str, int, int, float]) -> dict[str, object]:
    return drive(*job)


def drive(name: str, races: int, laps: int, max_race_s: float = 1200.0) -> dict[str, object]:
    """One track's row: its races driven one after the other from a standing start."""
    env = registry.build(
        "simulator", {"name": "track_driving", "track": name, "laps": laps, "end_m": None}
    )
    fails, times, limit_ticks = [], [], 0
    for race in range(races):
        seed = race_seed(0, race, 0)
        driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(seed))
        _, info = env.reset(seed=seed % (2**31))
        driver.reset(info)
        tick = 0
        while tick < max_race_s * 1000 // 20:
            _, _, terminated, truncated, info = env.step(driver.act())
            driver.observe(info)
            if terminated or truncated:
                break
            tick += 1
        limit_ticks += driver.limit_ticks
        if info.get("off_track") or not info.get("finished"):
            late = "" if info.get("off_track") else f" not finished in {max_race_s:.0f} s"
            fails.append(f"race {race} at {info.get('progress_m', 0.0):.0f}m{late}")
        else:
            times.append(tick * 0.02)
    row = {
        "track": name,
        "length_m": f"{env.unwrapped.track.length_m:.0f}",
        "races": races,
        "laps": laps,
        "off": len(fails),
        "where": "; ".join(fails) or "-",
        "mean_s": f"{np.mean(times):.1f}" if times else "-",
        "limit_ticks": limit_ticks,
    }
    env.close()
    return row


def main() -> None:
    """Print one line per track (and write the CSV)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("tracks", nargs="*", help="track names (default: e_track_5 + TORCS's)")
    parser.add_argument("--races", type=int, default=3)
    parser.add_argument("--laps", type=int, default=1)
    parser.add_argument("--csv", help="also write the table to this CSV file")
    parser.add_argument("--before", help="an earlier table: its 'off' becomes column 'before'")
    parser.add_argument("--jobs", type=int, default=1, help="tracks driven at a time")
    parser.add_argument("--max-race-s", type=float, default=1200.0, help="a race's time limit")
    args = parser.parse_args()
    names = args.tracks or ["e_track_5", *sorted(torcs_track_files())]
    before = {}
    if args.before:
        with open(args.before, newline="") as old:
            before = {row["track"]: row["off"] for row in csv.DictReader(old)}
    rows = []
    jobs = [(name, args.races, args.laps, args.max_race_s) for name in names]
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        for row in pool.map(_drive_one, jobs):
            if args.before:
                row["before"] = before.get(str(row["track"]), "-")
            rows.append(row)
            print(
                f"{row['track']:14s} off {row['off']}/{args.races} ({row['where']}) "
                f"mean {row['mean_s']} s limit_ticks {row['limit_ticks']}"
                + (f" before {row['before']}" if args.before else ""),
                flush=True,
            )
    clean = sum(r["off"] == 0 for r in rows)
    print(f"{len(rows)} tracks, {clean} with no race off; load average {os.getloadavg()[0]:.1f}")
    if args.csv:
        columns = (*COLUMNS[:5], "before", *COLUMNS[5:]) if args.before else COLUMNS
        with open(args.csv, "w", newline="") as out:
            writer = csv.DictWriter(out, columns, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
