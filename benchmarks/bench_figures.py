"""Fig. 4 for K = 40: draw time (figure built and written as PNG on Agg) of the per-macro-Axes
version this replaced (its code copied here verbatim from commit 278a16f) against the current
one, in the same run; prints both and the ratio (the machine is noisy). Then the PNG that
``plot_macros`` writes (the same layout rasterised by Pillow) in process, and both PNG paths as
a fresh process pays for them (imports included), with the load average.

    .venv/bin/python benchmarks/bench_figures.py
"""

from __future__ import annotations

import io
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from macrolab.generation import figures  # noqa: E402
from macrolab.generation.library import Macro, MacroLibrary  # noqa: E402
from macrolab.generation.stage import generate_library  # noqa: E402
from macrolab.generation.synthetic import synthetic_driving_primitives  # noqa: E402


def per_macro_axes(
    library: MacroLibrary,
    *,
    max_macros: int | None = None,
    columns: int = 8,
    title: str | None = None,
) -> Any:
    """Fig. 4 as it was before (commit 278a16f), verbatim: one Axes per macro."""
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
                edges,
                values,
                where="post",
                lw=1.2,
                color=figures.MOVEMENT_COLOURS.get(name),
                label=name,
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


def best_of(draw, library, repeat=3):
    """(wall s, CPU s), each the best of ``repeat``; CPU time is what a shared machine's load
    distorts least."""
    wall = cpu = math.inf
    for _ in range(repeat):
        began, began_cpu = time.perf_counter(), time.process_time()
        draw(library).savefig(io.BytesIO(), dpi=110, format="png")
        wall = min(wall, time.perf_counter() - began)
        cpu = min(cpu, time.process_time() - began_cpu)
    return wall, cpu


def main() -> None:
    library = generate_library(
        synthetic_driving_primitives(n_races=2, seed=0), k=40, eps_duration_ms=1500,
        distance={"name": "diff"}, selector={"name": "maximin"}, seed=0,
    ).library  # fmt: skip
    best_of(figures.macro_figure, library, 1)  # warm up fonts and caches
    old = best_of(per_macro_axes, library)
    new = best_of(figures.macro_figure, library)
    artists = (len(per_macro_axes(library).findobj()), len(figures.macro_figure(library).findobj()))
    print(
        f"Fig. 4, K=40, per-macro Axes (before): {old[0]:.3f} s wall, {old[1]:.3f} s CPU, "
        f"{artists[0]} artists"
    )
    print(
        f"Fig. 4, K=40, one Axes (now):          {new[0]:.3f} s wall, {new[1]:.3f} s CPU, "
        f"{artists[1]} artists"
    )
    print(f"now / before: {new[0] / old[0]:.2f} wall, {new[1] / old[1]:.2f} CPU")
    with tempfile.TemporaryDirectory() as scratch:
        png = Path(scratch) / "f.png"
        pil = best_of(lambda lib: _Saved(figures.plot_macros, lib, png), library)
        print(
            f"Fig. 4 PNG, Pillow (plot_macros):     {pil[0]:.3f} s wall, {pil[1]:.3f} s CPU; "
            f"matplotlib / Pillow: {new[0] / pil[0]:.1f}x wall, {new[1] / pil[1]:.1f}x CPU"
        )
        fresh(library, Path(scratch))


class _Saved:
    """``best_of`` calls ``.savefig`` on what it draws; plot_macros has written its file."""

    def __init__(self, plot, library: MacroLibrary, path: Path) -> None:
        plot(library, path)

    def savefig(self, *args: Any, **kwargs: Any) -> None:
        pass


def fresh(library: MacroLibrary, scratch: Path) -> None:
    """Both PNG paths as a new process pays for them (Python start-up and imports included)."""
    import os
    import subprocess
    import sys

    lib = scratch / "lib.json"
    library.save(lib)
    load = (
        f"from macrolab.generation.library import MacroLibrary as M; lib = M.load({str(lib)!r})\n"
    )
    scripts = {
        "matplotlib": load + "from macrolab.files import atomic_save_figure\n"
        "from macrolab.generation.figures import macro_figure\n"
        f"atomic_save_figure({str(scratch / 'm.png')!r}, macro_figure(lib), dpi=110)\n",
        "Pillow": load + "from macrolab.generation.figures import plot_macros\n"
        f"plot_macros(lib, {str(scratch / 'p.png')!r})\n",
    }
    walls = {}
    for name, script in scripts.items():
        subprocess.run([sys.executable, "-c", script], check=True)  # warm the OS caches
        began = time.perf_counter()
        subprocess.run([sys.executable, "-c", script], check=True)
        walls[name] = time.perf_counter() - began
    print(
        f"as a fresh process (load {os.getloadavg()[0]:.1f}): matplotlib {walls['matplotlib']:.2f} s,"
        f" Pillow {walls['Pillow']:.2f} s: {walls['matplotlib'] / walls['Pillow']:.1f}x"
    )


if __name__ == "__main__":
    main()
