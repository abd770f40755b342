"""The Macro-Action Generator (the paper's Eq. 2): every short consecutive span of primitives.

A candidate ``c_j = a_u . a_{u+1} ... a_v`` is a consecutive span of primitive actions inside
one race whose total duration is at most eps_Duration. Candidates are kept as index spans
``[start, stop)`` into the :class:`~macrolab.primitives.Primitives` arrays, never as copies:
at scale there are millions.

Generation order (fixed, and what "the first candidate" of Eq. 5 refers to): by race in file
order, then by start index ``u`` ascending, then by end index ``v`` ascending. Single primitives
are candidates when their own duration fits; a primitive held longer than eps_Duration is in
no candidate. No span ever crosses from one race into the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from macrolab.primitives import Primitives


@dataclass(frozen=True)
class Candidates:
    """Macro-action candidates as index spans into one :class:`Primitives`.

    Attributes:
        start: int64[N], first primitive row of each candidate (``u``).
        stop: int64[N], one past the last primitive row (``v + 1``), so ``stop > start``.
    """

    start: np.ndarray
    stop: np.ndarray

    def __post_init__(self) -> None:
        if self.start.shape != self.stop.shape or self.start.ndim != 1:
            raise ValueError("start and stop must be 1-d arrays of the same length")

    def __len__(self) -> int:
        return len(self.start)

    @property
    def n_primitives(self) -> np.ndarray:
        """int64[N]: how many primitives each candidate holds."""
        return self.stop - self.start

    def duration_ms(self, primitives: Primitives) -> np.ndarray:
        """int64[N]: total duration of each candidate in ms."""
        cumulative = np.concatenate(([0], np.cumsum(primitives.duration_ms, dtype=np.int64)))
        return cumulative[self.stop] - cumulative[self.start]

    def subset(self, indices: np.ndarray) -> Candidates:
        """The candidates at ``indices``, in that order."""
        indices = np.asarray(indices, dtype=np.int64)
        return Candidates(self.start[indices], self.stop[indices])


def generate_candidates(primitives: Primitives, eps_duration_ms: float) -> Candidates:
    """All spans ``u..v`` within one race with total duration <= ``eps_duration_ms``.

    Vectorised: for each ``u`` the longest admissible span is found with one
    ``searchsorted`` on the cumulative durations (integer ms, so the comparison is exact),
    then all spans are laid out in generation order. O(n log n + N).
    """
    if eps_duration_ms < 0:
        raise ValueError(f"eps_duration_ms must be >= 0, got {eps_duration_ms}")
    n = len(primitives)
    if n == 0:
        empty = np.zeros(0, np.int64)
        return Candidates(empty, empty.copy())
    duration = primitives.duration_ms.astype(np.int64)
    cumulative = np.concatenate(([0], np.cumsum(duration)))  # cumulative[i] = sum of rows < i
    bounds = primitives.race_bounds()
    race_end = np.repeat(bounds[1:], np.diff(bounds))  # exclusive end row of each row's race
    # Spans u..v fit when cumulative[v + 1] - cumulative[u] <= eps (durations are integers).
    eps = int(np.floor(min(float(eps_duration_ms), float(cumulative[-1]))))
    limit = cumulative[:-1] + eps
    max_stop = np.searchsorted(cumulative, limit, side="right") - 1
    max_stop = np.minimum(max_stop, race_end)
    u = np.arange(n, dtype=np.int64)
    count = np.maximum(max_stop - u, 0)
    total = int(count.sum())
    start = np.repeat(u, count)
    first = np.cumsum(count) - count  # position of each u's first span in the output
    stop = start + 1 + (np.arange(total, dtype=np.int64) - np.repeat(first, count))
    return Candidates(start, stop)
