"""The paper's Fig. 5 (section time per learning episode) and Fig. 6 (driven paths on the map).

Fig. 4 (the selected macros' movement traces) is drawn by :mod:`macrolab.generation.figures`.
All functions take plain arrays, so the notebook can draw them from MLflow data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def _pyplot() -> Any:
    from macrolab.plotting import pyplot

    return pyplot()


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` finite values at each episode (NaN before any)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    sums = np.cumsum(np.where(finite, values, 0.0))
    counts = np.cumsum(finite)
    lagged_sums = (
        np.concatenate((np.zeros(window), sums[:-window]))
        if len(values) > window
        else np.zeros(len(values))
    )
    lagged_counts = (
        np.concatenate((np.zeros(window), counts[:-window]))
        if len(values) > window
        else np.zeros(len(values))
    )
    n = counts - lagged_counts
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums - lagged_sums) / np.maximum(n, 1), np.nan)


def plot_section_time_curves(
    ax: Any,
    curves: Mapping[str, Sequence[np.ndarray]],
    *,
    window: int = 100,
    demonstrator_s: float | None = None,
) -> None:
    """Section time of each completed training episode, one colour per arm (the paper's Fig. 5).

    ``curves`` maps an arm to one array per seed (NaN where the episode did not finish). Dots
    are single completed episodes, lines the trailing mean over ``window`` completed episodes.
    """
    colours = {"human": "tab:blue", "pbd": "tab:orange"}
    for i, (arm, per_seed) in enumerate(curves.items()):
        colour = colours.get(arm, f"C{i + 2}")
        for j, curve in enumerate(per_seed):
            curve = np.asarray(curve, dtype=np.float64)
            episodes = np.arange(1, len(curve) + 1)
            done = np.isfinite(curve)
            ax.plot(episodes[done], curve[done], ".", ms=1.5, alpha=0.15, color=colour)
            ax.plot(
                episodes,
                running_mean(curve, window),
                color=colour,
                lw=1.2,
                alpha=0.9,
                label=arm if j == 0 else None,
            )
    if demonstrator_s is not None and np.isfinite(demonstrator_s):
        ax.axhline(demonstrator_s, ls="--", color="gray", label="demonstrator")
    ax.set_xlabel("learning episode")
    ax.set_ylabel("section time of completed episodes [s]")
    ax.set_title(f"Fig. 5: section time per episode (lines: mean of {window})")
    ax.legend(fontsize=8)


def section_time_figure(
    curves: Mapping[str, Sequence[np.ndarray]],
    *,
    window: int = 100,
    demonstrator_s: float | None = None,
) -> Any:
    """Fig. 5 as its own figure."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    plot_section_time_curves(ax, curves, window=window, demonstrator_s=demonstrator_s)
    fig.tight_layout()
    return fig


def paths_figure(
    track_outline: Mapping[str, np.ndarray],
    paths: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    section: Mapping[str, np.ndarray] | None = None,
    title: str = "Fig. 6: driven paths",
    zoom_to_section: bool = False,
) -> Any:
    """Driven paths on the track map (the paper's Fig. 6).

    Args:
        track_outline: ``centre``, ``left``, ``right`` arrays of shape (n, 2), world metres.
        paths: label -> (x, y) arrays, e.g. ``demonstrator``, ``human``, ``pbd``.
        section: optional ``start`` / ``end`` (2,) points marking the timed section.
        zoom_to_section: limit the axes to the paths' extent (plus a margin).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    for edge in ("left", "right"):
        if edge in track_outline:
            xy = np.asarray(track_outline[edge])
            ax.plot(xy[:, 0], xy[:, 1], color="black", lw=0.8)
    if "centre" in track_outline:
        xy = np.asarray(track_outline["centre"])
        ax.plot(xy[:, 0], xy[:, 1], color="gray", lw=0.5, ls=":")
    colours = {"demonstrator": "tab:green", "human": "tab:blue", "pbd": "tab:orange"}
    extent = []
    for i, (label, (x, y)) in enumerate(paths.items()):
        x, y = np.asarray(x), np.asarray(y)
        ax.plot(x, y, lw=1.3, color=colours.get(label, f"C{i + 3}"), label=label)
        extent.append((x.min(), x.max(), y.min(), y.max()))
    if section is not None:
        for key, marker in (("start", ">"), ("end", "s")):
            if key in section:
                p = np.asarray(section[key])
                ax.plot(p[0], p[1], marker, color="red", ms=8, label=f"section {key}")
    if zoom_to_section and extent:
        e = np.asarray(extent)
        margin = 25.0
        ax.set_xlim(e[:, 0].min() - margin, e[:, 1].max() + margin)
        ax.set_ylim(e[:, 2].min() - margin, e[:, 3].max() + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig
