"""Figures of macro libraries, like the paper's Fig. 4: each macro's movements over time.

Each macro is a cell of a grid; inside it every movement has its own strip and scale, in the
paper's device units (wheel 40..60 centred at 50, pedals 50 released .. 100), the units of
Fig. 3 (:mod:`macrolab.demonstrations.figures`; both convert through :mod:`macrolab.units`).
Cells share one time scale, so a longer macro is a longer trace.

Drawn for speed: one layout (:func:`_macro_layout`, a few hundred primitives) that
:func:`plot_macros` rasterises with Pillow, without importing matplotlib (tens of milliseconds
for K = 40), and :func:`macro_figure` turns into a matplotlib ``Figure`` of few artists for
notebooks (docs/interop.md, "Figures").
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.files import atomic_write_bytes
from macrolab.generation.library import Macro, MacroLibrary
from macrolab.plotting import DEVICE_LIMITS, DEVICE_TICKS, MOVEMENT_COLOURS, device_scale
from macrolab.units import MOVEMENT_RANGES

#: Short strip labels (the y label of each movement's strip).
STRIP_LABELS = {"steer": "wheel", "accel": "accel.", "brake": "brake"}
#: Layout in inches: a cell's width, a strip's height, the title band above each grid row.
CELL_W_IN, STRIP_H_IN, TITLE_H_IN, ROW_GAP_IN = 1.9, 0.36, 0.34, 0.12
#: Space between two cells, as a share of the longest macro.
CELL_GAP = 0.14
#: Pixels per inch of the PNG.
DPI = 110
#: matplotlib's default font, inside its package folder (the PNG's text looks the same).
DEJAVU = ("mpl-data", "fonts", "ttf", "DejaVuSans.ttf")


@dataclass
class _Text:
    """A text of the layout: position (inches, y up), alignment, size (points), colour."""

    x: float
    y: float
    text: str
    ha: str
    va: str
    size: float
    colour: str = "black"
    linespacing: float = 1.2


@dataclass
class _Layout:
    """Fig. 4 as drawing primitives in inches (y up), shared by both renderers: the PNG that
    :func:`plot_macros` rasterises directly and the matplotlib ``Figure`` of
    :func:`macro_figure`."""

    width: float
    height: float
    backgrounds: list[tuple[float, float, float, float]] = field(default_factory=list)
    grid: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    # per movement: colour, then x and y with NaN between macros
    traces: list[tuple[str, list[float], list[float]]] = field(default_factory=list)
    texts: list[_Text] = field(default_factory=list)


def plot_macros(
    library: MacroLibrary,
    path: str | os.PathLike[str],
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Path:
    """Draw each macro's movements over time in a grid (see the module doc); write a PNG.

    ``title`` replaces the default heading ("<shown> of <K> macro-actions"). Rasterised
    directly with Pillow (matplotlib's own dependency) from the same layout as
    :func:`macro_figure`: no matplotlib import, tens of milliseconds for K = 40.

    Written atomically (temp file in the same folder, then renamed). Returns the path.
    """
    layout = _macro_layout(library, max_macros=max_macros, columns=columns, title=title)
    image = _raster(layout, DPI)
    return atomic_write_bytes(Path(path), lambda handle: image.save(handle, format="PNG"))


def macro_figure(
    library: MacroLibrary,
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Any:
    """Fig. 4 as a matplotlib ``Figure`` (for notebooks and tests), the layout :func:`plot_macros`
    writes.

    The whole grid is one Axes in inch coordinates (frame off): per movement one line for all
    macros, one collection of strip backgrounds and one of grid lines, and text only for the
    titles and the scales, which is what keeps K = 40 at a fraction of a second.
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure

    layout = _macro_layout(library, max_macros=max_macros, columns=columns, title=title)
    figure = Figure(figsize=(layout.width, layout.height))
    axis = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axis.set_axis_off()
    axis.set_xlim(0.0, layout.width)
    axis.set_ylim(0.0, layout.height)
    boxes = [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)] for x0, y0, x1, y1 in layout.backgrounds]
    axis.add_collection(PolyCollection(boxes, facecolors="0.95", edgecolors="none"))
    axis.add_collection(LineCollection(layout.grid, colors="0.8", linewidths=0.4))
    for colour, xs, ys in layout.traces:
        axis.plot(xs, ys, lw=1.1, color=colour, solid_joinstyle="miter")
    for t in layout.texts:
        axis.text(t.x, t.y, t.text, ha=t.ha, va=t.va, fontsize=t.size, color=t.colour,
                  linespacing=t.linespacing)  # fmt: skip
    return figure


def _macro_layout(
    library: MacroLibrary, *, max_macros: int | None, columns: int, title: str | None
) -> _Layout:
    """Where everything of Fig. 4 goes (inches): the cells' strips, traces, grid and texts."""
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
    layout = _Layout(width, height)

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
    for k, macro in enumerate(macros):
        r, c = divmod(k, columns)
        x0 = left_in + c * CELL_W_IN
        edges = x0 + np.concatenate(([0], np.cumsum(macro.duration_ms))) / 1000.0 * per_s
        for j in range(strips):
            xs, ys = traces[j]
            xs += list(np.repeat(edges, 2)[1:-1]) + [math.nan]
            ys += list(strip_y(r, j, np.repeat(scaled[k][0][:, j], 2))) + [math.nan]
            y0, y1 = float(strip_y(r, j, limits[j][0])), float(strip_y(r, j, limits[j][1]))
            layout.backgrounds.append((x0, y0, x0 + cell_w, y1))
            layout.grid += [
                ((x, y0), (x, y1)) for x in x0 + np.arange(grid_step, longest, grid_step) * per_s
            ]
            y = float(strip_y(r, j, neutral[j]))
            layout.grid.append(((x0, y), (x0 + cell_w, y)))
        layout.texts.append(_Text(x0 + cell_w / 2, float(strip_y(r, 0, limits[0][1])) + 0.03,
                                  macro_title(k, macro), "center", "bottom", 6.2,
                                  linespacing=1.1))  # fmt: skip
    for j, name in enumerate(names):
        colour = MOVEMENT_COLOURS.get(name, f"C{j}")
        layout.traces.append((colour, *traces[j]))
        for r in range(rows):  # the strip's name on every row, its scale on the first
            middle = float(strip_y(r, j, sum(limits[j]) / 2))
            label = STRIP_LABELS.get(name, name)
            if r == 0:
                layout.texts.append(_Text(left_in - 0.22, middle, label, "right", "center", 6.5,
                                          colour))  # fmt: skip
                scale = "\n".join(f"{t:g}" for t in reversed(ticks[j]))
                layout.texts.append(_Text(left_in - 0.04, middle, scale, "right", "center", 5,
                                          "0.35", 0.95))  # fmt: skip
            else:
                layout.texts.append(_Text(left_in - 0.04, middle, label, "right", "center", 6.5,
                                          colour))  # fmt: skip
    last = (len(macros) - 1) // columns
    bottom = float(strip_y(last, strips - 1, limits[-1][0])) - 0.03
    for c in range(min(columns, len(macros) - last * columns)):
        x0 = left_in + c * CELL_W_IN
        layout.texts.append(_Text(x0, bottom, "0", "left", "top", 5.5, "0.35"))
        layout.texts.append(_Text(x0 + cell_w, bottom, f"{longest:.2g} s", "right", "top", 5.5,
                                  "0.35"))  # fmt: skip
    _heading(layout, library, len(macros), title, on_device, ticks, longest, grid_step)
    return layout


def _heading(
    layout: _Layout,
    library: MacroLibrary,
    shown_count: int,
    title: str | None,
    on_device: bool,
    ticks: list[tuple[float, ...]],
    longest: float,
    grid_step: float,
) -> None:
    """The title and the line that says which scale and time span the cells show."""
    shown = f"{shown_count} of {len(library)}" if shown_count < len(library) else f"{len(library)}"
    layout.texts.append(_Text(layout.width / 2, layout.height - 0.1,
                              title or f"{shown} macro-actions", "center", "top", 10))  # fmt: skip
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
    layout.texts.append(_Text(layout.width / 2, layout.height - 0.36,
                              f"{scale}\neach cell spans 0..{longest:.2g} s (the longest macro "
                              f"shown), grey lines every {grid_step:g} s",
                              "center", "top", 6.5, "0.3"))  # fmt: skip


#: matplotlib's named colours this module uses, and its default cycle (``C0``..``C9``).
_TABLEAU = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
_NAMED = dict(zip(("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                   "tab:pink", "tab:gray", "tab:olive", "tab:cyan"), _TABLEAU, strict=True))  # fmt: skip


def _rgb(colour: str) -> tuple[int, int, int]:
    """A matplotlib colour string ("0.35" grey, "tab:blue", "C3", "#hex", a name) as RGB."""
    from PIL import ImageColor

    try:
        grey = float(colour)
    except ValueError:
        pass
    else:
        return (round(255 * grey),) * 3
    if colour.startswith("C") and colour[1:].isdigit():
        colour = _TABLEAU[int(colour[1:]) % len(_TABLEAU)]
    rgb = ImageColor.getrgb(_NAMED.get(colour, colour))
    return rgb[0], rgb[1], rgb[2]


def _raster(layout: _Layout, dpi: float) -> Any:
    """The layout drawn with Pillow on a white RGB image of ``dpi`` pixels per inch."""
    from PIL import Image, ImageDraw

    size = (round(layout.width * dpi), round(layout.height * dpi))
    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)

    def px(x: float, y: float) -> tuple[float, float]:
        return x * dpi, (layout.height - y) * dpi

    for x0, y0, x1, y1 in layout.backgrounds:
        (a, top), (b, low) = px(x0, y1), px(x1, y0)
        draw.rectangle((a, top, b, low), fill=_rgb("0.95"))
    grey = _rgb("0.8")
    for start, stop in layout.grid:
        draw.line((px(*start), px(*stop)), fill=grey, width=1)
    line_px = max(1, round(1.1 * dpi / 72))
    for colour, xs, ys in layout.traces:
        points: list[tuple[float, float]] = []
        for x, y in (*zip(xs, ys, strict=True), (math.nan, math.nan)):
            if math.isnan(x):
                if len(points) > 1:
                    draw.line(points, fill=_rgb(colour), width=line_px, joint="curve")
                points = []
            else:
                points.append(px(x, y))
    fonts: dict[float, Any] = {}
    for t in layout.texts:
        if t.size not in fonts:
            fonts[t.size] = _font(t.size * dpi / 72)
        _draw_text(draw, px(t.x, t.y), t, fonts[t.size], t.size * dpi / 72)
    return image


def _font(pixels: float) -> Any:
    """matplotlib's DejaVu Sans at ``pixels`` (found without importing matplotlib), else
    Pillow's bundled font (its fixed bitmap font where FreeType is missing)."""
    import importlib.util

    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        with contextlib.suppress(OSError):
            return ImageFont.truetype(str(Path(folder, *DEJAVU)), pixels)
    try:
        return ImageFont.load_default(size=pixels)
    except (TypeError, ImportError, OSError):  # Pillow < 10.1, or built without FreeType
        return ImageFont.load_default()


def _draw_text(draw: Any, at: tuple[float, float], text: _Text, font: Any, pixels: float) -> None:
    """One (multi-line) text aligned at ``at`` as matplotlib aligns it (ha, va)."""
    spacing = max(0.0, (text.linespacing - 1.0) * pixels)
    left, top, right, bottom = draw.multiline_textbbox((0, 0), text.text, font=font,
                                                       spacing=spacing)  # fmt: skip
    w, h = right - left, bottom - top
    x = {"left": 0.0, "center": -w / 2, "right": -w}[text.ha]
    y = {"top": 0.0, "center": -h / 2, "bottom": -h}[text.va]
    align = {"left": "left", "center": "center", "right": "right"}[text.ha]
    draw.multiline_text((at[0] + x - left, at[1] + y - top), text.text, font=font,
                        fill=_rgb(text.colour), spacing=spacing, align=align)  # fmt: skip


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
