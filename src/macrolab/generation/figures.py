"""Figures of macro libraries, like the paper's Fig. 4: each macro's movements over time.

Each macro is a cell of a grid; inside it every movement has its own strip and scale, in the
paper's device units (wheel 40..60 centred at 50, pedals 50 released .. 100), the units of
Fig. 3 (:mod:`macrolab.demonstrations.figures`; both convert through :mod:`macrolab.units`).
Cells share one time scale, so a longer macro is a longer trace.

Drawn for speed (a fraction of a second for K = 40 on the Agg backend; docs/interop.md,
"Figures"): few artists, see :func:`macro_figure`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.files import atomic_save_figure
from macrolab.generation.library import Macro, MacroLibrary
from macrolab.plotting import DEVICE_LIMITS, DEVICE_TICKS, MOVEMENT_COLOURS, device_scale
from macrolab.units import MOVEMENT_RANGES

#: Short strip labels (the y label of each movement's strip).
STRIP_LABELS = {"steer": "wheel", "accel": "accel.", "brake": "brake"}
#: Layout in inches: a cell's width, a strip's height, the title band above each grid row.
CELL_W_IN, STRIP_H_IN, TITLE_H_IN, ROW_GAP_IN = 1.9, 0.36, 0.34, 0.12
#: Space between two cells, as a share of the longest macro.
CELL_GAP = 0.14


def plot_macros(
    library: MacroLibrary,
    path: str | os.PathLike[str],
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Path:
    """Draw each macro's movements over time in a grid (see the module doc); write a PNG.

    ``title`` replaces the default heading ("<shown> of <K> macro-actions").

    Written atomically (temp file in the same folder, then renamed). Returns the path.
    """
    path = Path(path)
    figure = macro_figure(library, max_macros=max_macros, columns=columns, title=title)
    return atomic_save_figure(path, figure, dpi=110, format="png")


def macro_figure(
    library: MacroLibrary,
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Any:
    """The matplotlib ``Figure`` :func:`plot_macros` writes (for notebooks and tests).

    The whole grid is one Axes in inch coordinates (frame off): per movement one line for all
    macros, one collection of strip backgrounds and one of grid lines, and text only for the
    titles and the scales, which is what keeps K = 40 at a fraction of a second.
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure

    macros = library.macros if max_macros is None else library.macros[:max_macros]
    names = tuple(library.movement_names)
    count = max(1, len(macros))
    columns = max(1, min(columns, count))
    rows = math.ceil(count / columns)
    strips = len(names)
    row_h = TITLE_H_IN + strips * STRIP_H_IN + ROW_GAP_IN
    head_h, foot_h, left_in, right_in = 0.75, 0.3, 0.75, 0.15
    width = left_in + columns * CELL_W_IN + right_in
    height = head_h + rows * row_h + foot_h
    figure = Figure(figsize=(width, height))
    axis = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axis.set_axis_off()
    axis.set_xlim(0.0, width)
    axis.set_ylim(0.0, height)

    longest = max((macro.total_ms for macro in macros), default=1) / 1000.0
    cell_w = CELL_W_IN * (1.0 - CELL_GAP)
    per_s = cell_w / longest  # inches per second of macro
    scaled = [device_scale(names, macro.movements) for macro in macros]
    on_device = all(flag for _, flag in scaled) if scaled else names == tuple(DEVICE_LIMITS)
    limits, ticks, neutral = _scales(names, on_device, [values for values, _ in scaled])
    grid_step = 0.5 if longest > 0.6 else 0.1
    strip_inner = STRIP_H_IN - 0.04

    def strip_y(r: int, j: int, value: Any) -> Any:
        """Inch height of ``value`` of movement ``j`` in grid row ``r``."""
        low, high = limits[j]
        bottom = height - head_h - r * row_h - TITLE_H_IN - (j + 1) * STRIP_H_IN
        return bottom + (np.asarray(value, dtype=np.float64) - low) / (high - low) * strip_inner

    traces: list[tuple[list[float], list[float]]] = [([], []) for _ in names]
    backgrounds, grid = [], []
    for k, macro in enumerate(macros):
        r, c = divmod(k, columns)
        x0 = left_in + c * CELL_W_IN
        edges = x0 + np.concatenate(([0], np.cumsum(macro.duration_ms))) / 1000.0 * per_s
        for j in range(strips):
            xs, ys = traces[j]
            xs += list(np.repeat(edges, 2)[1:-1]) + [math.nan]
            ys += list(strip_y(r, j, np.repeat(scaled[k][0][:, j], 2))) + [math.nan]
            y0, y1 = float(strip_y(r, j, limits[j][0])), float(strip_y(r, j, limits[j][1]))
            backgrounds.append([(x0, y0), (x0 + cell_w, y0), (x0 + cell_w, y1), (x0, y1)])
            grid += [
                [(x, y0), (x, y1)] for x in x0 + np.arange(grid_step, longest, grid_step) * per_s
            ]
            y = float(strip_y(r, j, neutral[j]))
            grid.append([(x0, y), (x0 + cell_w, y)])
        axis.text(x0 + cell_w / 2, float(strip_y(r, 0, limits[0][1])) + 0.03, macro_title(k, macro),
                  ha="center", va="bottom", fontsize=6.2, linespacing=1.1)  # fmt: skip
    axis.add_collection(PolyCollection(backgrounds, facecolors="0.95", edgecolors="none"))
    axis.add_collection(LineCollection(grid, colors="0.8", linewidths=0.4))
    for j, name in enumerate(names):
        colour = MOVEMENT_COLOURS.get(name, f"C{j}")
        axis.plot(*traces[j], lw=1.1, color=colour, solid_joinstyle="miter")
        for r in range(rows):  # the strip's name on every row, its scale on the first
            middle = float(strip_y(r, j, sum(limits[j]) / 2))
            label = STRIP_LABELS.get(name, name)
            if r == 0:
                axis.text(left_in - 0.22, middle, label, ha="right", va="center", fontsize=6.5,
                          color=colour)  # fmt: skip
                scale = "\n".join(f"{t:g}" for t in reversed(ticks[j]))
                axis.text(left_in - 0.04, middle, scale, ha="right", va="center", fontsize=5,
                          linespacing=0.95, color="0.35")  # fmt: skip
            else:
                axis.text(left_in - 0.04, middle, label, ha="right", va="center", fontsize=6.5,
                          color=colour)  # fmt: skip
    last = (len(macros) - 1) // columns
    bottom = float(strip_y(last, strips - 1, limits[-1][0])) - 0.03
    for c in range(min(columns, len(macros) - last * columns)):
        x0 = left_in + c * CELL_W_IN
        axis.text(x0, bottom, "0", ha="left", va="top", fontsize=5.5, color="0.35")
        axis.text(x0 + cell_w, bottom, f"{longest:.2g} s", ha="right", va="top", fontsize=5.5,
                  color="0.35")  # fmt: skip

    shown = f"{len(macros)} of {len(library)}" if len(macros) < len(library) else f"{len(library)}"
    axis.text(width / 2, height - 0.1, title or f"{shown} macro-actions", ha="center", va="top",
              fontsize=10)  # fmt: skip
    wheel = ""
    if on_device and tuple(ticks[0]) != DEVICE_TICKS["steer"]:
        low, _, high = ticks[0]
        wheel = f" (the wheel strip shows {low:g}..{high:g}, the range these macros use)"
    scale = (
        "device scale, as Fig. 3: wheel 40..60 (50 centred, 60 = full left), "
        f"pedals 50 (released)..100{wheel}"
        if on_device
        else "normalised units (0 = no input)"
    )
    axis.text(width / 2, height - 0.36, f"{scale}\neach cell spans 0..{longest:.2g} s "
              f"(the longest macro shown), grey lines every {grid_step:g} s",
              ha="center", va="top", fontsize=6.5, color="0.3", linespacing=1.2)  # fmt: skip
    return figure


def macro_title(k: int, macro: Macro) -> str:
    """Which macro a cell shows: its index ``b<k+1>`` (the paper's b_k), its name if it has one
    and its duration, then where it came from (the race and primitive rows of a demonstration,
    or its source file)."""
    head = (
        f"b{k + 1}" + (f" {macro.name}" if macro.name else "") + f" · {macro.total_ms / 1000:.2f} s"
    )
    provenance = macro.provenance
    if "race" in provenance and "start" in provenance:
        stop = int(provenance.get("stop", int(provenance["start"]) + len(macro)))
        return f"{head}\nrace {provenance['race']}, rows {provenance['start']}-{stop - 1}"
    if provenance.get("source"):
        return f"{head}\n{Path(str(provenance['source'])).name}"
    return head


def wheel_half_range(values: list[np.ndarray]) -> float:
    """Device units either side of 50 that the wheel strip shows: the library's largest wheel
    input rounded up to a whole unit (at least 2, at most the device's 10), so small steering
    is visible; the strip's scale says which."""
    column = np.concatenate([v[:, 0] for v in values]) if values else np.full(1, 50.0)
    largest = float(np.max(np.abs(column - 50.0))) if len(column) else 0.0
    return float(min(10.0, max(2.0, math.ceil(largest - 1e-9))))


def _scales(
    names: tuple[str, ...], on_device: bool, values: list[np.ndarray]
) -> tuple[list[tuple[float, float]], list[tuple[float, ...]], list[float]]:
    """Per movement: axis limits, ticks and the neutral value (no input)."""
    limits, ticks, neutral = [], [], []
    for j, name in enumerate(names):
        if on_device and name == "steer":
            half = wheel_half_range(values)
            limits.append((50.0 - 1.15 * half, 50.0 + 1.15 * half))
            ticks.append((50.0 - half, 50.0, 50.0 + half))
            neutral.append(50.0)
            continue
        if on_device:
            low, high = DEVICE_LIMITS[name]
            limits.append((low, high))
            ticks.append(DEVICE_TICKS[name])
            neutral.append(50.0)
            continue
        if name in MOVEMENT_RANGES:
            low, high = MOVEMENT_RANGES[name]
        else:
            column = np.concatenate([v[:, j] for v in values]) if values else np.zeros(1)
            low, high = float(np.min(column)), float(np.max(column))
            if high <= low:
                low, high = low - 1.0, high + 1.0
        pad = 0.08 * (high - low)
        limits.append((low - pad, high + pad))
        ticks.append((low, 0.0, high) if low < 0.0 < high else (low, high))
        neutral.append(0.0 if low <= 0.0 <= high else low)
    return limits, ticks, neutral
