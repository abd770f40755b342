"""The paper's Fig. 5 (section time per learning episode) and Fig. 6 (driven paths on the map).

Fig. 4 (the selected macros' movement traces) is drawn by :mod:`macrolab.generation.figures`.
All functions take plain arrays, so the notebook can draw them from MLflow data.
"""

from __future__ import annotations

import warnings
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


def mean_band(
    per_seed: Sequence[np.ndarray], window: int, *, level: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(mean, low, high, n)`` per episode over seeds of each seed's trailing mean.

    Each seed's curve is its trailing mean over ``window`` completed episodes
    (:func:`running_mean`); at each episode the mean is taken over the seeds that have one
    (``n``), and the band is Student's t interval of that mean at ``level`` (NaN with fewer
    than two seeds).
    """
    from scipy import stats

    length = max((len(c) for c in per_seed), default=0)
    smoothed = np.full((len(per_seed), length), np.nan)
    for i, curve in enumerate(per_seed):
        smoothed[i, : len(curve)] = running_mean(np.asarray(curve, dtype=np.float64), window)
    n = np.isfinite(smoothed).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: no seed has one yet
        mean = np.nanmean(smoothed, axis=0) if len(per_seed) else np.zeros(0)
        sd = np.nanstd(smoothed, axis=0, ddof=1) if len(per_seed) else np.zeros(0)
        t = stats.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1))
        half = np.where(n >= 2, t * sd / np.sqrt(np.maximum(n, 1)), np.nan)
    return mean, mean - half, mean + half, n


def _plot_unfinished_arm(ax: Any, arm: str, per_seed: list[np.ndarray], colour: str) -> str:
    """An arm with no completed episode: an empty legend entry; returns the note saying so."""
    episodes = max((len(c) for c in per_seed), default=0)
    ax.plot([], [], color=colour, lw=1.6, label=f"{arm}: none finished")
    return (
        f"{arm}: no training episode finished the section "
        f"({episodes} episodes x {len(per_seed)} seed{'s' if len(per_seed) != 1 else ''})"
    )


def _plot_arm(
    ax: Any,
    arm: str,
    per_seed: list[np.ndarray],
    finished: list[int],
    colour: str,
    *,
    window: int,
    dots: bool,
) -> np.ndarray:
    """One arm's dots, mean line and band; returns the band's values from a quarter of
    training on (what the y axis must span)."""
    mean, low, high, n = mean_band(per_seed, window)
    episodes = np.arange(1, len(mean) + 1)
    if dots:
        for curve in per_seed:
            done = np.isfinite(curve)
            ax.plot(np.flatnonzero(done) + 1, curve[done], ".", ms=1.0, alpha=0.3 / len(per_seed),
                    color=colour, rasterized=True)  # fmt: skip
    seeds = len(per_seed)
    never = sum(1 for f in finished if f == 0)
    label = f"{arm} (mean of {seeds} seed{'s' if seeds != 1 else ''}"
    label += f"; {never} never finished)" if never else ")"
    ax.plot(episodes, mean, color=colour, lw=1.6, label=label, zorder=3)
    if np.isfinite(low).any():
        ax.fill_between(episodes, low, high, color=colour, alpha=0.35, lw=0, zorder=2)
    skip = len(mean) // 4
    lows = np.where(np.isfinite(low), low, mean)[skip:]
    highs = np.where(np.isfinite(high), high, mean)[skip:]
    return np.concatenate((lows[np.isfinite(lows)], highs[np.isfinite(highs)]))


def _fit_axes(
    ax: Any,
    curves: Mapping[str, Sequence[np.ndarray]],
    shown: list[np.ndarray],
    plotted: list[str],
    dots: bool,
) -> None:
    """Axis limits: x over the longest run, y over the ``shown`` values; the single episodes
    of the ``plotted`` arms left above the y axis are counted in the legend."""
    values = np.concatenate(shown) if shown else np.zeros(0)
    longest = max((len(c) for per_seed in curves.values() for c in per_seed), default=0)
    if longest:
        ax.set_xlim(0, longest + 1)
    if len(values):
        low, high = float(np.min(values)), float(np.max(values))
        pad = max(0.15 * (high - low), 0.05 if plotted else 2.0)
        ax.set_ylim(low - pad, high + pad)
        top = high + pad
        hidden = sum(
            int(sum(int((np.asarray(c) > top).sum()) for c in curves[arm])) for arm in plotted
        )
        if dots and hidden:
            ax.plot([], [], ".", color="0.5", label=f"single episodes ({hidden:,} above the axis)")


def _label_axes(
    ax: Any, curves: Mapping[str, Sequence[np.ndarray]], notes: list[str], window: int
) -> None:
    """The notes of arms that never finished, the axis labels, the title and the legend."""
    if notes:
        ax.text(0.5, 0.5, "\n".join(notes), transform=ax.transAxes, ha="center", va="center",
                fontsize=9, color="tab:red", wrap=True,
                bbox={"facecolor": "white", "edgecolor": "tab:red", "alpha": 0.9})  # fmt: skip
    ax.set_xlabel("learning episode")
    ax.set_ylabel("section time of completed episodes [s]")
    several = any(len(per_seed) > 1 for per_seed in curves.values())
    band = ", 95% band over seeds" if several else ""
    ax.set_title(f"Fig. 5: section time per episode (mean of {window}{band})", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")


def plot_section_time_curves(
    ax: Any,
    curves: Mapping[str, Sequence[np.ndarray]],
    *,
    window: int = 100,
    demonstrator_s: float | None = None,
    dots: bool = True,
) -> None:
    """Section time per learning episode, per arm: the mean over seeds and its 95% band (the
    paper's Fig. 5, over seeds).

    ``curves`` maps an arm to one array per seed (NaN where the episode did not finish). Lines
    are the mean over seeds of each seed's trailing mean over ``window`` completed episodes,
    bands Student's t 95% interval of that mean (none from one seed); dots are single
    completed episodes. The y axis spans the bands from a quarter of training on, so the
    seconds where the arms differ fill it (dots above it are counted in the legend). An arm
    with no completed episode says so on the figure.
    """
    colours = {"human": "tab:blue", "pbd": "tab:orange"}
    shown: list[np.ndarray] = []
    plotted: list[str] = []
    notes: list[str] = []
    for i, (arm, per_seed) in enumerate(curves.items()):
        colour = colours.get(arm, f"C{i + 2}")
        per_seed = [np.asarray(c, dtype=np.float64) for c in per_seed]
        finished = [int(np.isfinite(c).sum()) for c in per_seed]
        if not any(finished):
            notes.append(_plot_unfinished_arm(ax, arm, per_seed, colour))
            continue
        shown.append(_plot_arm(ax, arm, per_seed, finished, colour, window=window, dots=dots))
        plotted.append(arm)
    if demonstrator_s is not None and np.isfinite(demonstrator_s):
        ax.axhline(demonstrator_s, ls="--", color="gray", label="demonstrator")
        shown.append(np.array([demonstrator_s]))
    _fit_axes(ax, curves, shown, plotted, dots)
    _label_axes(ax, curves, notes, window)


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
