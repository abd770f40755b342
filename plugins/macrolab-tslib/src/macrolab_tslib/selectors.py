"""Selector ``medoid_kcenter``: farthest-first selection seeded at a medoid, not at c1.

The paper's Maximin starts from ``b1 = c1``, the first candidate in generation order: the
first primitive of the first race, usually the car pulling away from the grid, a macro the
policy will rarely want. Every later choice is the candidate farthest from those chosen, so
the first pick steers the whole set. This selector keeps the farthest-first rule (Gonzalez's
k-center traversal, hence the same 2-approximation of the k-center radius whatever the seed)
but seeds it at a *typical* candidate:

1. draw ``sample_size`` candidates uniformly from ``rng`` (without replacement);
2. the seed ``b1`` is the candidate whose mean distance to the sample is smallest (a sample
   medoid: the most central macro, computed with ``sample_size`` calls of
   ``distance.one_to_all``, never an N x N matrix);
3. then as Maximin: each next ``b_k`` maximises the minimum distance to the chosen set, ties
   to the lowest index, duplicates (distance 0) only once nothing else remains.

Cost: ``sample_size + K - 1`` rows of N distances. Reproducible from ``rng`` (the selector's
only random draw is the sample); ``sample_size >= N`` uses every candidate (the exact medoid,
no randomness at all).

It follows the selector protocol (:class:`macrolab.protocols.Selector`): ``select(primitives,
candidates, distance, k, rng) -> int64[k]`` in selection order.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from macrolab.errors import ConfigError
from macrolab.generation.candidates import Candidates
from macrolab.generation.distances import Distance, Spans
from macrolab.generation.selectors import check_k
from macrolab.primitives import Primitives
from macrolab.registry import register


def sample_medoid(spans: Spans, distance: Distance, sample: np.ndarray, bar: Any = None) -> int:
    """The span with the smallest total distance to the spans in ``sample`` (lowest on ties)."""
    total = np.zeros(len(spans), np.float64)
    for j in sample:
        total += distance.one_to_all(spans, int(j))
        if bar is not None:
            bar.update(1)
    return int(np.argmin(total))


def farthest_first(
    spans: Spans, distance: Distance, k: int, seed: int, bar: Any = None
) -> np.ndarray:
    """Gonzalez's farthest-first traversal from ``seed``: int64[k] span indices."""
    n = len(spans)
    chosen = np.empty(k, np.int64)
    chosen[0] = seed
    taken = np.zeros(n, bool)
    taken[seed] = True
    nearest = distance.one_to_all(spans, seed)
    for step in range(1, k):
        best = int(np.argmax(np.where(taken, -1.0, nearest)))  # lowest index among ties
        chosen[step] = best
        taken[best] = True
        if step < k - 1:
            np.minimum(nearest, distance.one_to_all(spans, best), out=nearest)
        if bar is not None:
            bar.update(1)
    return chosen


@register("selector", "medoid_kcenter")
class MedoidKCenter:
    """Farthest-first (k-center) selection seeded at a sample medoid instead of c1."""

    def __init__(self, sample_size: int = 32, progress: bool = False) -> None:
        """Args:
        sample_size: candidates drawn to locate the medoid; more is closer to the exact
            medoid and costs one distance row each.
        progress: show a progress bar over the distance rows.
        """
        if isinstance(sample_size, bool) or not isinstance(sample_size, int) or sample_size < 1:
            raise ConfigError(
                f"selector.sample_size must be a whole number >= 1, got {sample_size!r}"
            )
        self.sample_size = sample_size
        self.progress = bool(progress)
        self.last_info: dict[str, int] = {}

    def select(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """K candidate indices in selection order, the first being the sample medoid."""
        n = len(candidates)
        check_k(k, n)
        spans = Spans.from_candidates(primitives, candidates)
        if self.sample_size >= n:
            sample = np.arange(n, dtype=np.int64)
        else:
            rng = rng if rng is not None else np.random.default_rng(0)
            sample = np.sort(rng.choice(n, size=self.sample_size, replace=False))
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=len(sample) + k - 1, desc="medoid_kcenter", unit="row", leave=False)
        try:
            seed = sample_medoid(spans, distance, sample, bar)
            chosen = farthest_first(spans, distance, k, seed, bar)
        finally:
            if bar is not None:
                bar.close()
        self.last_info = {"medoid": seed, "sample_size": len(sample)}
        return chosen
