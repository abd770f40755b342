"""Synthetic human-like driving primitives: the bundled example, benchmark and test data.

Not a simulation: a scripted stand-in for the paper's human driver (Fig. 3), used where a
realistic primitive stream is needed without a simulator (the bundled example CSV, the
benchmarks at 100 races, tests). Each race is two laps of E-Track 5's corner sequence
(straight, left, right, left, long straight, left, right, left, straight). On straights the
driver mostly accelerates with small steering corrections and the odd lift or brake tap; before
a corner they brake; in a corner they steer towards its side with corrections and partial
throttle. Values are quantised to the paper's device resolution (whole device units: steps of
0.1 for steer, 0.02 for the pedals), durations to whole 20 ms ticks, and equal neighbours are
merged as a recorder's segmentation would. About 600 primitives and 2,000 candidates (at
eps_Duration = 1,500 ms) per race, like the paper's one race.
"""

from __future__ import annotations

import numpy as np

from macrolab.primitives import Primitives
from macrolab.units import DRIVING_MOVEMENTS, TICK_MS

# (kind, length in m, side: +1 left, -1 right); E-Track 5's straights and merged turn halves.
E_TRACK_5_LAP: tuple[tuple[str, float, int], ...] = (
    ("straight", 100.0, 0),
    ("corner", 231.3, 1),
    ("corner", 148.4, -1),
    ("corner", 231.3, 1),
    ("straight", 200.0, 0),
    ("corner", 231.3, 1),
    ("corner", 148.4, -1),
    ("corner", 231.3, 1),
    ("straight", 100.0, 0),
)

STEER_STEP = 0.1  # one device unit of the wheel (40..60)
PEDAL_STEP = 0.02  # one device unit of a pedal (50..100)


def synthetic_driving_primitives(
    n_races: int = 1, laps_per_race: int = 2, seed: int = 0
) -> Primitives:
    """Primitives of ``n_races`` scripted human-like races (see the module docstring)."""
    rng = np.random.default_rng(seed)
    movements: list[np.ndarray] = []
    durations: list[np.ndarray] = []
    races: list[np.ndarray] = []
    for race in range(n_races):
        m, d = _race(rng, laps_per_race)
        movements.append(m)
        durations.append(d)
        races.append(np.full(len(d), race, np.int32))
    return Primitives.from_arrays(
        np.concatenate(movements),
        np.concatenate(durations),
        np.concatenate(races),
        DRIVING_MOVEMENTS,
    )


def _race(rng: np.random.Generator, laps: int) -> tuple[np.ndarray, np.ndarray]:
    rows: list[tuple[float, float, float, int]] = []
    skill = rng.uniform(0.85, 1.15)  # this race's pace and steadiness
    for _ in range(laps):
        for kind, length_m, side in E_TRACK_5_LAP:
            if kind == "straight":
                _straight(rng, rows, length_m / (19.0 * skill))
            else:
                _brake_in(rng, rows)
                _corner(rng, rows, length_m / (14.0 * skill), side)
    movements = np.array([r[:3] for r in rows], np.float64)
    duration = np.array([r[3] for r in rows], np.int64)
    movements[:, 0] = np.clip(np.round(movements[:, 0] / STEER_STEP) * STEER_STEP, -1, 1)
    movements[:, 1:] = np.clip(np.round(movements[:, 1:] / PEDAL_STEP) * PEDAL_STEP, 0, 1)
    movements = movements.astype(np.float32)
    # A recorder starts a new primitive only when some movement changes.
    keep = np.ones(len(duration), bool)
    keep[1:] = np.any(movements[1:] != movements[:-1], axis=1)
    group = np.cumsum(keep) - 1
    merged = np.zeros(int(group[-1]) + 1, np.int64)
    np.add.at(merged, group, duration)
    return movements[keep], merged


def _ticks(rng: np.random.Generator, mean_ms: float, sigma: float = 0.6) -> int:
    ms = rng.lognormal(np.log(mean_ms), sigma)
    return int(max(1, round(ms / TICK_MS))) * TICK_MS


def _straight(rng: np.random.Generator, rows: list, seconds: float) -> None:
    left = seconds * 1000.0
    accel = rng.uniform(0.7, 1.0)
    while left > 0:
        d = _ticks(rng, 520)
        roll = rng.random()
        steer = rng.choice([-0.1, 0.0, 0.0, 0.1])
        if roll < 0.08:  # a brake tap: accelerator and brake used in alternation (paper Fig. 3)
            rows.append((steer, 0.0, rng.uniform(0.1, 0.4), _ticks(rng, 200)))
        elif roll < 0.18:  # a lift
            rows.append((steer, 0.0, 0.0, _ticks(rng, 300)))
        else:
            accel = float(np.clip(accel + rng.normal(0, 0.1), 0.5, 1.0))
            rows.append((steer, accel, 0.0, d))
        left -= rows[-1][3]


def _brake_in(rng: np.random.Generator, rows: list) -> None:
    for _ in range(int(rng.integers(1, 3))):
        rows.append((rng.choice([-0.1, 0.0, 0.0]), 0.0, rng.uniform(0.3, 0.9), _ticks(rng, 360)))


def _corner(rng: np.random.Generator, rows: list, seconds: float, side: int) -> None:
    left = seconds * 1000.0
    depth = rng.uniform(0.3, 0.6)  # how hard this corner is taken
    elapsed = 0.0
    while left > 0:
        phase = elapsed / (seconds * 1000.0)
        shape = np.sin(np.pi * min(phase, 1.0)) ** 0.5  # turn in, hold, unwind
        steer = side * (0.1 + depth * shape + rng.normal(0, 0.1))
        roll = rng.random()
        if roll < 0.2:
            accel, brake = 0.0, 0.0
        elif roll < 0.27:
            accel, brake = 0.0, rng.uniform(0.1, 0.5)
        else:
            accel, brake = rng.uniform(0.2, 0.5 + 0.4 * phase), 0.0
        rows.append((steer, accel, brake, _ticks(rng, 300)))
        left -= rows[-1][3]
        elapsed += rows[-1][3]
