"""What training produces: per-episode metrics, curves, greedy evaluations, the result.

Plain dataclasses, shared by the loop, the callbacks and the experiment's stages.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.protocols import Discretiser


@dataclass(frozen=True)
class EpisodeMetrics:
    """One training episode's metrics, handed to every callback (0-based ``episode``)."""

    episode: int
    ret: float
    section_time_s: float
    finished: bool
    off_track: bool
    truncated: bool
    decisions: int
    ticks: int
    epsilon: float
    macro_usage: np.ndarray

    def as_metrics(self, prefix: str = "train/") -> dict[str, float]:
        """Flat metric names for tracking (section time only when the episode finished)."""
        metrics = {
            f"{prefix}return": self.ret,
            f"{prefix}off_track": float(self.off_track),
            f"{prefix}finished": float(self.finished),
            f"{prefix}decisions": float(self.decisions),
            f"{prefix}epsilon": self.epsilon,
        }
        if self.finished:
            metrics[f"{prefix}section_time_s"] = self.section_time_s
        return metrics


@dataclass
class Evaluation:
    """A greedy run (epsilon 0, ties broken at random) after ``episode`` training episodes.

    ``path`` has per-tick columns ``time_s, x, y, progress_m, lateral_m, speed_mps, steer``
    (the state after each tick), for lateral deviation from the demonstrator's path and
    steering reversals per second.
    """

    episode: int
    section_time_s: float
    completed: bool
    off_track: bool
    ret: float
    ticks: int
    decisions: int
    macros: list[int]
    path: dict[str, np.ndarray] = field(repr=False)

    def summary(self) -> dict[str, Any]:
        """JSON-ready fields (no path)."""
        return {
            "episode": self.episode,
            "section_time_s": None if math.isnan(self.section_time_s) else self.section_time_s,
            "completed": self.completed,
            "off_track": self.off_track,
            "return": self.ret,
            "ticks": self.ticks,
            "decisions": self.decisions,
            "macros": self.macros,
        }

    def as_metrics(self, prefix: str = "eval/") -> dict[str, float]:
        metrics = {
            f"{prefix}completed": float(self.completed),
            f"{prefix}return": self.ret,
            f"{prefix}decisions": float(self.decisions),
        }
        if self.completed:
            metrics[f"{prefix}section_time_s"] = self.section_time_s
        return metrics


@dataclass
class Curves:
    """Per-episode training curves (index = episode)."""

    ret: np.ndarray
    section_time_s: np.ndarray
    finished: np.ndarray
    off_track: np.ndarray
    truncated: np.ndarray
    decisions: np.ndarray
    ticks: np.ndarray
    epsilon: np.ndarray
    macro_usage: np.ndarray

    FIELDS = (
        "ret",
        "section_time_s",
        "finished",
        "off_track",
        "truncated",
        "decisions",
        "ticks",
        "epsilon",
        "macro_usage",
    )

    @classmethod
    def empty(cls, episodes: int, n_macros: int) -> Curves:
        return cls(
            ret=np.zeros(episodes),
            section_time_s=np.full(episodes, np.nan),
            finished=np.zeros(episodes, bool),
            off_track=np.zeros(episodes, bool),
            truncated=np.zeros(episodes, bool),
            decisions=np.zeros(episodes, np.int64),
            ticks=np.zeros(episodes, np.int64),
            epsilon=np.zeros(episodes),
            macro_usage=np.zeros((episodes, n_macros), np.int64),
        )

    def grown(self, episodes: int) -> Curves:
        """A copy with room for ``episodes`` (a resumed run may train longer)."""
        out = Curves.empty(episodes, self.macro_usage.shape[1])
        n = min(episodes, len(self.ret))
        for name in self.FIELDS:
            getattr(out, name)[:n] = getattr(self, name)[:n]
        return out

    def truncated_to(self, episodes: int) -> Curves:
        return Curves(**{name: getattr(self, name)[:episodes].copy() for name in self.FIELDS})

    def metrics(self, episode: int) -> EpisodeMetrics:
        return EpisodeMetrics(
            episode=episode,
            ret=float(self.ret[episode]),
            section_time_s=float(self.section_time_s[episode]),
            finished=bool(self.finished[episode]),
            off_track=bool(self.off_track[episode]),
            truncated=bool(self.truncated[episode]),
            decisions=int(self.decisions[episode]),
            ticks=int(self.ticks[episode]),
            epsilon=float(self.epsilon[episode]),
            macro_usage=self.macro_usage[episode].copy(),
        )

    def arrays(self, prefix: str = "curves__") -> dict[str, np.ndarray]:
        return {prefix + name: getattr(self, name) for name in self.FIELDS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "curves__") -> Curves:
        return cls(**{name: np.array(arrays[prefix + name]) for name in cls.FIELDS})

    def to_csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(
            ["episode", "return", "section_time_s", "finished", "off_track", "truncated",
             "decisions", "ticks", "epsilon"]
        )  # fmt: skip
        for e in range(len(self.ret)):
            time_s = "" if math.isnan(self.section_time_s[e]) else f"{self.section_time_s[e]:.4f}"
            writer.writerow(
                [e, f"{self.ret[e]:.6g}", time_s, int(self.finished[e]), int(self.off_track[e]),
                 int(self.truncated[e]), int(self.decisions[e]), int(self.ticks[e]),
                 f"{self.epsilon[e]:.6g}"]
            )  # fmt: skip
        return buffer.getvalue()


@dataclass
class TrainingResult:
    """What :func:`train` returns (and writes to ``out_dir``).

    Attributes:
        q: float64[n_states, n_macros], the learnt Q-table.
        visits: int64[n_states, n_macros], updates per (state, macro).
        curves: per-episode curves.
        evaluations: the greedy evaluations, every ``eval_every`` episodes and at the end.
        final: the last evaluation (after all episodes).
        path_used: ``compiled`` or ``generic``.
        discretiser: the (fitted) discretiser; ``discretiser.describe(state)`` reads a state.
        episodes: episodes trained in total.
        wall_s: wall-clock seconds of training in this call (not counting evaluation).
        ticks_per_s: simulated ticks per wall-clock second of training in this call.
        resumed_wall_s, resumed_cpu_s: the training wall and CPU seconds (child processes
            such as TORCS included, :func:`macrolab.cputime.cpu_seconds`) of the earlier calls
            this one resumed from (their checkpoint keeps the sums; 0 for a fresh start).
            :attr:`whole_wall_s` is the whole training's, however often it was stopped.
        files: name -> path of what was written to ``out_dir``.
        guided: bool[episodes], the episodes that drove the guide (``training.guide_share``),
            not the learner's choices.
        exploring: bool[episodes], the episodes that started part-way along the section
            (``training.exploring_starts``): their times and finishes are not the section's.
    """

    q: np.ndarray
    visits: np.ndarray
    curves: Curves
    evaluations: list[Evaluation]
    final: Evaluation
    path_used: str
    discretiser: Discretiser
    episodes: int
    wall_s: float
    ticks_per_s: float
    resumed_wall_s: float = 0.0
    resumed_cpu_s: float = 0.0
    files: dict[str, Path] = field(default_factory=dict)
    guided: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    exploring: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))

    @property
    def from_the_line(self) -> np.ndarray:
        """bool[episodes]: the learner's own episodes from the section's start (neither guided
        nor an exploring start), whose times and finishes are the section's."""
        own = np.ones(len(self.curves.ret), dtype=np.bool_)
        for mask in (self.guided, self.exploring):
            if len(mask) == len(own):
                own &= ~mask
        return own

    @property
    def whole_wall_s(self) -> float:
        """Wall seconds of the whole training: this call's and those it resumed from."""
        return self.wall_s + self.resumed_wall_s
