"""Figures of macro libraries, like the paper's Fig. 4: each macro's movement traces over time."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.files import atomic_save_figure
from macrolab.generation.library import Macro, MacroLibrary

#: Trace colours by movement name (others cycle through matplotlib's defaults).
MOVEMENT_COLOURS = {"steer": "tab:blue", "accel": "tab:green", "brake": "tab:red"}


def plot_macros(
    library: MacroLibrary,
    path: str | os.PathLike[str],
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Path:
    """Draw each macro's movements as step traces over time (s) in a grid; write a PNG.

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
    """The matplotlib ``Figure`` :func:`plot_macros` writes (for notebooks and tests)."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    macros = library.macros if max_macros is None else library.macros[:max_macros]
    count = max(1, len(macros))
    columns = max(1, min(columns, count))
    rows = math.ceil(count / columns)
    height = 1.45 * rows + 0.9
    figure = Figure(figsize=(1.9 * columns + 0.6, height))
    # Same limits on every axis instead of sharex/sharey: matplotlib's shared axes cost
    # O(K^2) (15 s of 16 for K = 120).
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).ravel()
    figure.subplots_adjust(
        left=0.05, right=0.99, bottom=0.55 / height, top=1 - 0.75 / height, wspace=0.12, hspace=0.45
    )
    longest = max((macro.total_ms for macro in macros), default=1) / 1000.0
    lines = {}
    for k, (axis, macro) in enumerate(zip(axes, macros, strict=False)):
        edges = np.concatenate(([0], np.cumsum(macro.duration_ms))) / 1000.0
        for j, name in enumerate(library.movement_names):
            values = np.append(macro.movements[:, j], macro.movements[-1, j])
            (line,) = axis.step(
                edges, values, where="post", lw=1.2, color=MOVEMENT_COLOURS.get(name), label=name
            )
            lines.setdefault(name, line)
        axis.axhline(0.0, color="0.8", lw=0.5, zorder=0)
        axis.set_xlim(0, longest)
        axis.set_ylim(-1.1, 1.1)
        axis.xaxis.set_major_locator(MaxNLocator(4))
        axis.set_yticks([-1.0, 0.0, 1.0])
        bottom = k >= len(macros) - columns  # no macro below it
        axis.tick_params(labelsize=6, length=2, labelbottom=bottom, labelleft=k % columns == 0)
        if bottom:
            axis.set_xlabel("time (s)", fontsize=7)
        axis.set_title(_label(k, macro), fontsize=6.5)
    for axis in axes[len(macros) :]:
        axis.set_visible(False)
    # heading and legend in the top 0.4 inch, whatever the figure's height (the first row's
    # titles start below it)
    figure.legend(
        list(lines.values()),
        list(lines),
        loc="upper right",
        bbox_to_anchor=(0.995, 1 - 0.04 / height),
        ncols=len(lines),
        fontsize=8,
    )
    shown = f"{len(macros)} of {len(library)}" if len(macros) < len(library) else f"{len(library)}"
    figure.suptitle(title or f"{shown} macro-actions", fontsize=10, y=1 - 0.1 / height, va="top")
    return figure


def _label(k: int, macro: Macro) -> str:
    provenance = macro.provenance
    head = macro.name or f"b{k + 1}"
    if "race" in provenance and "start" in provenance:
        return f"{head}: race {provenance['race']} [{provenance['start']}, {provenance['stop']})"
    return f"{head} ({macro.total_ms / 1000:.2f} s)"
