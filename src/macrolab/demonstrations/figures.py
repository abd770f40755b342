"""Figures of a demonstration: movement traces like the paper's Fig. 3, and summary statistics.

Fig. 3 of the paper plots the first race's wheel, accelerator and brake on the device scale
(wheel 40..60, pedals 50..100) over time, as held values. :func:`plot_race_traces` draws the same
from segmented primitives; :func:`plot_summary` shows primitives per race, the hold-duration
histogram and the lap times.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.ticker
import numpy as np

from macrolab.files import atomic_save_figure
from macrolab.plotting import DEVICE_LIMITS, MOVEMENT_COLOURS, device_scale, pyplot
from macrolab.plotting import MOVEMENT_LABELS as LABELS
from macrolab.primitives import Primitives

plt = pyplot()


def plot_race_traces(
    primitives: Primitives,
    race: int = 0,
    path: str | Path | None = None,
    *,
    seconds: float | None = None,
    title: str | None = None,
) -> plt.Figure:
    """One race's movements over time on the paper's device scale (held values, as Fig. 3).

    ``seconds`` limits the plot to the race's first seconds (the whole race by default).
    """
    rows = np.flatnonzero(primitives.race == race)
    if len(rows) == 0:
        raise ValueError(f"no primitives for race {race}")
    movements = primitives.movements[rows].astype(np.float64)
    durations = primitives.duration_ms[rows] / 1000.0
    start = np.concatenate(([0.0], np.cumsum(durations)))
    names = primitives.movement_names
    device, on_device = device_scale(names, movements)
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 1.9 * len(names) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    for j, (axis, name) in enumerate(zip(axes, names, strict=True)):
        values = np.append(device[:, j], device[-1, j])
        axis.step(start, values, where="post", lw=0.8, color=MOVEMENT_COLOURS.get(name, f"C{j}"))
        axis.set_ylabel(LABELS.get(name, name))
        if on_device and name in DEVICE_LIMITS:
            axis.set_ylim(*DEVICE_LIMITS[name])
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(0, seconds if seconds else start[-1])
    fig.suptitle(
        title or f"Driving record of race {race}: {len(rows)} primitive actions, {start[-1]:.1f} s"
    )
    fig.tight_layout()
    if path is not None:
        atomic_save_figure(path, fig, dpi=120)
    return fig


def plot_summary(
    primitives: Primitives,
    lap_times_s: Sequence[Sequence[float]] = (),
    path: str | Path | None = None,
) -> plt.Figure:
    """Primitives per race, the hold-duration histogram and the lap times of a demonstration."""
    fig, (ax_count, ax_hold, ax_laps) = plt.subplots(1, 3, figsize=(14, 3.8))
    races, counts = np.unique(primitives.race, return_counts=True)
    ax_count.bar(races, counts, color="C0")
    ax_count.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True, min_n_ticks=1))
    ax_count.set_xlabel("race")
    ax_count.set_ylabel("primitive actions")
    ax_count.set_title(f"primitives per race (total {len(primitives)})")

    durations = primitives.duration_ms
    if len(durations):
        bins = np.arange(0, min(int(durations.max()), 3000) + 40, 40)
        ax_hold.hist(np.minimum(durations, bins[-1]), bins=bins, color="C1")
        median = float(np.median(durations))
        ax_hold.axvline(median, color="k", lw=1, ls="--", label=f"median {median:.0f} ms")
        ax_hold.legend()
    ax_hold.set_xlabel("hold duration (ms)")
    ax_hold.set_ylabel("primitives")
    ax_hold.set_title("hold durations")

    for r, laps in enumerate(lap_times_s):
        if len(laps):
            ax_laps.plot(np.arange(1, len(laps) + 1), laps, "o-", label=f"race {r}", ms=4)
    ax_laps.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True, min_n_ticks=1))
    ax_laps.set_xlabel("lap")
    ax_laps.set_ylabel("lap time (s)")
    ax_laps.set_title("lap times")
    if any(len(laps) for laps in lap_times_s):
        ax_laps.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    if path is not None:
        atomic_save_figure(path, fig, dpi=120)
    return fig
