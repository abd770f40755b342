"""Segmentation of a tick log into primitive actions (the paper's Eq. 1).

A person holds the wheel and pedals still for a while, then changes them. Segmentation turns
the per-tick movements of a recording back into those holds: consecutive ticks whose movements
stay within a tolerance become one primitive action ``[m^1 .. m^M, d]`` whose duration ``d`` is
their span. Options (config group ``segmentation``, see ``docs/demonstrations.md``):

``quantisation``
    Round every tick's movements to a grid first: a step per movement name (the default: wheel
    0.01 = a tenth of a device unit, pedals 0.02 = one device unit), one step for all movements,
    ``device`` (whole units of the paper's device scale: wheel 0.1, pedals 0.02) or ``none``.
    Recorded values of an analogue device jitter; rounding removes what no one meant.
``tolerance``
    Within one primitive, each movement's largest minus smallest tick value stays <= this
    (normalised units; one number or one per movement). 0 with quantisation means "a new
    primitive at every change of the quantised value".
``min_duration_ms``
    A primitive shorter than this is absorbed into the neighbour whose movements are closest
    (that neighbour keeps its movements and gains the duration); 0 keeps every change. Default
    60 ms (three ticks).
``max_duration_ms``
    A primitive longer than this is split into equal whole-tick pieces (``null``: never). Useful
    because a macro candidate can never contain a primitive longer than eps_Duration.

The movements of a primitive are the mean of its ticks, put back on the quantisation grid;
durations are whole ticks in ms, and the durations of a race add up to the race's length.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from macrolab.compiling import announce
from macrolab.config import to_container
from macrolab.demonstrations.recording import RaceLog
from macrolab.errors import ConfigError
from macrolab.primitives import Primitives
from macrolab.units import DEVICE_QUANTUM, DRIVING_MOVEMENTS, MOVEMENT_RANGES, TICK_MS

announce()  # one line on stderr if this process compiles a kernel

SEGMENTATION_KEYS = ("name", "quantisation", "tolerance", "min_duration_ms", "max_duration_ms")


@dataclass(frozen=True)
class SegmentationOptions:
    """How a tick log becomes primitives (see the module docstring for each option).

    ``quantisation`` and ``tolerance`` hold one value per movement, in movement order; a
    quantisation step of 0 means "not quantised".
    """

    movement_names: tuple[str, ...] = DRIVING_MOVEMENTS
    quantisation: tuple[float, ...] = (0.01, 0.02, 0.02)
    tolerance: tuple[float, ...] = (0.0, 0.0, 0.0)
    min_duration_ms: int = 60
    max_duration_ms: int | None = None

    @classmethod
    def from_config(
        cls,
        cfg: Mapping[str, Any] | None,
        movement_names: Sequence[str] = DRIVING_MOVEMENTS,
    ) -> SegmentationOptions:
        """Options from a ``segmentation`` config node; wrong keys or values raise ConfigError."""
        node = to_container(cfg) if cfg is not None else {}
        unknown = sorted(set(node) - set(SEGMENTATION_KEYS))
        if unknown:
            raise ConfigError(
                f"segmentation: unknown key {unknown[0]!r}; expected one of: "
                f"{', '.join(k for k in SEGMENTATION_KEYS if k != 'name')}"
            )
        names = tuple(movement_names)
        defaults = cls()
        default_steps = dict(zip(defaults.movement_names, defaults.quantisation, strict=True))
        quantisation = _per_movement(
            "segmentation.quantisation",
            node.get("quantisation", {n: default_steps.get(n, 0.0) for n in names}),
            names,
            device=True,
        )
        tolerance = _per_movement("segmentation.tolerance", node.get("tolerance", 0.0), names)
        min_ms = node.get("min_duration_ms", defaults.min_duration_ms)
        if isinstance(min_ms, bool) or not isinstance(min_ms, int) or min_ms < 0:
            raise ConfigError(
                f"segmentation.min_duration_ms must be a whole number of ms >= 0, got {min_ms!r}"
            )
        max_ms = node.get("max_duration_ms")
        if max_ms is not None and (
            isinstance(max_ms, bool) or not isinstance(max_ms, int) or max_ms <= 0
        ):
            raise ConfigError(
                f"segmentation.max_duration_ms must be null or a whole number of ms > 0, got {max_ms!r}"
            )
        if max_ms is not None and max_ms < min_ms:
            raise ConfigError(
                f"segmentation.max_duration_ms ({max_ms}) is below min_duration_ms ({min_ms})"
            )
        return cls(names, quantisation, tolerance, int(min_ms), max_ms)


def _per_movement(
    key: str, value: Any, names: tuple[str, ...], *, device: bool = False
) -> tuple[float, ...]:
    if device and (value is None or value == "none"):
        return tuple(0.0 for _ in names)
    if device and value == "device":
        missing = [n for n in names if n not in DEVICE_QUANTUM]
        if missing:
            raise ConfigError(f"{key}: 'device' has no step for movement {missing[0]!r}")
        return tuple(DEVICE_QUANTUM[n] for n in names)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ConfigError(
                f"{key}: unknown movement {unknown[0]!r}; movements: {', '.join(names)}"
            )
        values = [value.get(n, 0.0) for n in names]
    else:
        values = [value] * len(names)
    out = []
    for name, v in zip(names, values, strict=True):
        if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
            choices = "'device', 'none', " if device else ""
            raise ConfigError(
                f"{key}.{name} must be {choices}a number >= 0 (normalised units), got {v!r}"
            )
        out.append(float(v))
    return tuple(out)


@numba.njit(cache=True)
def _run_starts(values: np.ndarray, tolerance: np.ndarray) -> np.ndarray:
    """Start index of each maximal run of ticks whose per-movement range stays <= tolerance."""
    n, m = values.shape
    starts = np.empty(n, np.int64)
    if n == 0:
        return starts[:0]
    count = 1
    starts[0] = 0
    low = values[0].copy()
    high = values[0].copy()
    for t in range(1, n):
        breaks = False
        for j in range(m):
            v = values[t, j]
            lo = min(low[j], v)
            hi = max(high[j], v)
            if hi - lo > tolerance[j] + 1e-9:
                breaks = True
                break
        if breaks:
            starts[count] = t
            count += 1
            for j in range(m):
                low[j] = values[t, j]
                high[j] = values[t, j]
        else:
            for j in range(m):
                low[j] = min(low[j], values[t, j])
                high[j] = max(high[j], values[t, j])
    return starts[:count]


def quantise(movements: np.ndarray, options: SegmentationOptions) -> np.ndarray:
    """Movements rounded to the quantisation grid and clipped to their ranges (float64)."""
    values = np.asarray(movements, np.float64).copy()
    for j, (name, step) in enumerate(
        zip(options.movement_names, options.quantisation, strict=True)
    ):
        if step > 0:
            values[:, j] = np.round(values[:, j] / step) * step
        low, high = MOVEMENT_RANGES.get(name, (-np.inf, np.inf))
        values[:, j] = np.clip(values[:, j], low, high)
    return values


def segment_ticks(
    movements: np.ndarray,
    options: SegmentationOptions | None = None,
    *,
    dt_ms: int = TICK_MS,
) -> tuple[np.ndarray, np.ndarray]:
    """One race's per-tick movements -> (movements float32[n, M], duration_ms int32[n])."""
    options = options or SegmentationOptions()
    ticks = np.asarray(movements, np.float64)
    if ticks.ndim != 2 or ticks.shape[1] != len(options.movement_names):
        raise ValueError(
            f"movements has shape {ticks.shape}, expected (T, {len(options.movement_names)})"
        )
    if len(ticks) == 0:
        return np.zeros((0, ticks.shape[1]), np.float32), np.zeros(0, np.int32)
    values = quantise(ticks, options)
    tolerance = np.asarray(options.tolerance, np.float64)
    starts = _run_starts(values, tolerance)
    lengths = np.diff(np.append(starts, len(values)))
    means = np.add.reduceat(values, starts, axis=0) / lengths[:, None]
    run_values = quantise(means, options)
    run_ticks = lengths.astype(np.int64)

    min_ticks = int(np.ceil(options.min_duration_ms / dt_ms)) if options.min_duration_ms else 0
    if min_ticks > 1:
        run_values, run_ticks = _absorb_short(run_values, run_ticks, min_ticks, tolerance)
    if options.max_duration_ms is not None:
        max_ticks = max(1, options.max_duration_ms // dt_ms)
        run_values, run_ticks = _split_long(run_values, run_ticks, max_ticks)
    return run_values.astype(np.float32), (run_ticks * dt_ms).astype(np.int32)


def _absorb_short(
    values: np.ndarray, ticks: np.ndarray, min_ticks: int, tolerance: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Merge runs shorter than ``min_ticks`` into their closest neighbour, shortest first.

    A heap of the short runs and a linked list of the live ones: O(n log n).
    """
    n = len(ticks)
    vals = values.tolist()
    lens = [int(t) for t in ticks]
    prev = list(range(-1, n - 1))
    nxt = list(range(1, n + 1))
    nxt[-1] = -1
    alive = [True] * n
    tol = [float(t) + 1e-9 for t in tolerance]
    heap = [(lens[i], i) for i in range(n) if lens[i] < min_ticks]
    heapq.heapify(heap)
    live = n

    def unlink(k: int) -> None:
        alive[k] = False
        if prev[k] >= 0:
            nxt[prev[k]] = nxt[k]
        if nxt[k] >= 0:
            prev[nxt[k]] = prev[k]

    while heap and live > 1:
        length, i = heapq.heappop(heap)
        if not alive[i] or lens[i] != length:
            continue
        p, q = prev[i], nxt[i]
        here = vals[i]
        choices = [k for k in (p, q) if k >= 0]
        j = min(
            choices,
            key=lambda k: (sum((a - b) ** 2 for a, b in zip(vals[k], here, strict=True)), k),
        )
        lens[j] += lens[i]
        unlink(i)
        live -= 1
        grown = [j]
        # the runs on either side of the absorbed one now meet: with (near-)equal movements
        # they are one hold
        if (
            p >= 0
            and q >= 0
            and all(abs(a - b) <= t for a, b, t in zip(vals[p], vals[q], tol, strict=True))
        ):
            if lens[q] > lens[p]:
                vals[p] = vals[q]
            lens[p] += lens[q]
            unlink(q)
            live -= 1
            grown = [p]
        for k in grown:
            if lens[k] < min_ticks:
                heapq.heappush(heap, (lens[k], k))
    keep = [k for k in range(n) if alive[k]]
    return (
        np.asarray([vals[k] for k in keep], np.float64).reshape(len(keep), -1),
        np.asarray([lens[k] for k in keep], np.int64),
    )


def _split_long(
    values: np.ndarray, ticks: np.ndarray, max_ticks: int
) -> tuple[np.ndarray, np.ndarray]:
    pieces = np.maximum(1, -(-ticks // max_ticks))
    if np.all(pieces == 1):
        return values, ticks
    out_values = np.repeat(values, pieces, axis=0)
    out_ticks = np.concatenate(
        [
            np.diff(np.round(np.linspace(0, t, p + 1)).astype(np.int64))
            for t, p in zip(ticks, pieces, strict=True)
        ]
    )
    return out_values, out_ticks


def segment_races(
    races: Sequence[Any],
    options: SegmentationOptions | None = None,
) -> Primitives:
    """Segment every race (``RaceLog`` or float[T, M] movements) into one :class:`Primitives`.

    Race ids are 0..R-1 in the given order.
    """
    options = options or SegmentationOptions()
    all_movements, all_durations, all_races = [], [], []
    for race_id, race in enumerate(races):
        is_log = isinstance(race, RaceLog)
        movements = race.movements if is_log else race
        dt_ms = int(race.dt_ms) if is_log else TICK_MS
        values, durations = segment_ticks(movements, options, dt_ms=dt_ms)
        all_movements.append(values)
        all_durations.append(durations)
        all_races.append(np.full(len(durations), race_id, np.int32))
    m = len(options.movement_names)
    return Primitives.from_arrays(
        np.concatenate(all_movements) if all_movements else np.zeros((0, m), np.float32),
        np.concatenate(all_durations) if all_durations else np.zeros(0, np.int32),
        np.concatenate(all_races) if all_races else np.zeros(0, np.int32),
        movement_names=options.movement_names,
    )
