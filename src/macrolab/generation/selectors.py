"""Macro-Action Selectors (registry ``selector``): choose K representatives among candidates.

Protocol: a selector is an object with::

    select(primitives: Primitives, candidates: Candidates, distance: Distance, k: int,
           rng: numpy.random.Generator) -> int64[k]   # candidate indices, in selection order

Built-ins:

- ``maximin`` (the paper's Eq. 5-7): ``b1 = c1``, the first candidate in generation order;
  ``b2`` the candidate farthest from ``b1``; then each next ``b_k`` maximises the minimum
  distance to those already chosen. Ties go to the lowest candidate index. A candidate at
  distance 0 from a chosen one (a duplicate) is never chosen while a non-duplicate remains;
  once only duplicates remain, the lowest-index unchosen one is taken (K distinct indices are
  always returned). A running min-distance array makes it K-1 calls of ``one_to_all``:
  O(K * N) distance evaluations, no N x N matrix. Deterministic (no rng). It is Gonzalez's
  farthest-point traversal, so its k-center radius is at most twice the optimum.
- ``kmedoids``: FasterPAM (the maintained ``kmedoids`` package). Up to ``exact_max_n``
  candidates (``method: auto``, or always with ``method: exact``) on the full dissimilarity
  matrix, computed by the distance's compiled loops in float32. The matrix needs 4 N^2 bytes:
  ``max_memory_gib`` (default 24), or 90% of the machine's memory if that is less, bounds N
  (80,264 at 24 GiB). Beyond the bound the
  selector refuses with one line, or, with ``sample: true``, runs on a uniform random sample of
  the largest N that fits (drawn from ``rng``; the sample size is reported in the library).
  Above ``exact_max_n`` (or with ``method: clara``) it is CLARA (Kaufman & Rousseeuw): FasterPAM
  on ``clara_draws`` random samples of ``clara_sample`` candidates, each after the first
  holding the best medoids so far and starting from them; the medoids whose loss over *all*
  candidates (K ``one_to_all`` calls, no N x N matrix) is lowest win. Memory
  4 ``clara_sample``^2 bytes, time about linear in N; its loss against FasterPAM's on the full
  matrix is printed by ``benchmarks/bench_generation.py --kmedoids-scale``.
- ``random``: K distinct candidates uniformly at random from ``rng``, as a baseline.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from macrolab.errors import ConfigError, MacrolabError
from macrolab.generation.candidates import Candidates
from macrolab.generation.distances import Distance, Spans
from macrolab.primitives import Primitives
from macrolab.protocols import MaximinStepDistance, NearestUpdatingDistance
from macrolab.registry import register

BYTES_PER_GIB = 1024**3


def check_k(k: int, n_candidates: int) -> None:
    """Refuse ``k`` outside ``1..n_candidates`` with one line."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k <= 0:
        raise ConfigError(f"k must be a whole number > 0, got {k!r}")
    if k > n_candidates:
        raise MacrolabError(
            f"k={k} but there are only {n_candidates} candidates; lower k or raise eps_duration_ms"
        )


def maximin_select(
    spans: Spans, distance: Distance, k: int, *, progress: bool = False
) -> np.ndarray:
    """Eq. 5-7 over ``spans``: the greedy farthest-point selection with a running min array."""
    n = len(spans)
    check_k(k, n)
    chosen = np.empty(k, np.int64)
    chosen[0] = 0  # Eq. 5: b1 = c1
    nearest = distance.one_to_all(spans, 0)  # min distance of each candidate to the chosen set
    taken = np.zeros(n, bool)
    taken[0] = True
    update = _update_of(distance)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=k, initial=1, desc="maximin", unit="macro", leave=False, delay=2.0,
                   disable=None)  # fmt: skip  # none off a terminal (no \r in logs)
    # A metric's own step (Diff's) prunes with the triangle inequality and returns the next pick.
    pruned = distance.maximin_step if isinstance(distance, MaximinStepDistance) else None
    owner = np.zeros(n, np.int64)  # the step whose centre is nearest to each candidate
    # Chosen candidates can never win again; duplicates (0) only lose to positive distances.
    best = int(np.argmax(np.where(taken, -1.0, nearest)))  # lowest index among ties
    for step in range(1, k):
        chosen[step] = best
        taken[best] = True
        if step < k - 1:
            if pruned is not None:
                best = pruned(spans, chosen, step, nearest, owner, taken)
            else:
                update(spans, best, nearest)
                best = int(np.argmax(np.where(taken, -1.0, nearest)))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return chosen


def _update_of(distance: Distance) -> Any:
    """The distance's own ``update_nearest`` (:class:`NearestUpdatingDistance`), else the plain
    minimum over ``one_to_all``."""
    if isinstance(distance, NearestUpdatingDistance):
        return distance.update_nearest
    return _plain_update(distance)


def _plain_update(distance: Distance):
    """Maximin's step for a distance that offers only ``one_to_all``."""

    def update(spans: Spans, i: int, nearest: np.ndarray) -> None:
        np.minimum(nearest, distance.one_to_all(spans, i), out=nearest)

    return update


@register("selector", "maximin")
class Maximin:
    """The paper's Maximin selection (Eq. 5-7): greedy farthest point from c1."""

    #: deterministic: the seed does not change its answer (a cache may share it across seeds)
    uses_rng = False

    def __init__(self, progress: bool = True) -> None:
        self.progress = progress

    def select(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        return maximin_select(
            Spans.from_candidates(primitives, candidates), distance, k, progress=self.progress
        )


@register("selector", "random")
class RandomSelector:
    """K distinct candidates uniformly at random (baseline)."""

    def select(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        check_k(k, len(candidates))
        rng = rng if rng is not None else np.random.default_rng(0)
        return rng.choice(len(candidates), size=k, replace=False).astype(np.int64)


def kmedoids_max_n(max_memory_gib: float, bytes_per_entry: int = 4) -> int:
    """The largest N whose N x N matrix fits ``max_memory_gib`` (plus FasterPAM's O(N) state)."""
    return int(math.isqrt(int(max_memory_gib * BYTES_PER_GIB / bytes_per_entry)))


def physical_memory_gib() -> float | None:
    """This machine's physical memory in GiB, where the OS says (None elsewhere)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / BYTES_PER_GIB
    except (AttributeError, ValueError, OSError):
        return None


def _import_kmedoids() -> Any:
    """The kmedoids package, without scikit-learn unless something imported it already.

    ``import kmedoids`` imports scikit-learn (1-16 s here) only to give its estimator class a
    base; kmedoids falls back to ``object`` when that import fails, and the functions used here
    do not need it, so the import is made to fail for the moment kmedoids is imported.
    """
    import sys

    if "kmedoids" in sys.modules:
        return sys.modules["kmedoids"]
    hide = "sklearn" not in sys.modules
    if hide:
        sys.modules["sklearn"] = None  # type: ignore[assignment]  # makes `import sklearn` fail
    try:
        import kmedoids
    finally:
        if hide and sys.modules.get("sklearn", 0) is None:
            del sys.modules["sklearn"]
    return kmedoids


def medoid_loss(spans: Spans, distance: Distance, medoids: np.ndarray) -> float:
    """k-medoids' loss: the sum over every candidate of its distance to the nearest medoid.

    ``len(medoids)`` calls of ``one_to_all`` (O(K N) distances, O(N) memory)."""
    nearest = np.asarray(distance.one_to_all(spans, int(medoids[0])), dtype=np.float64).copy()
    update = _update_of(distance)
    for medoid in medoids[1:]:
        update(spans, int(medoid), nearest)
    return float(nearest.sum())


@register("selector", "kmedoids")
class KMedoids:
    """k-medoids (FasterPAM, the kmedoids package): on the distance matrix of the candidates
    up to ``exact_max_n``, by CLARA-style sampling above (see the module doc)."""

    def __init__(
        self,
        max_iter: int = 100,
        init: str = "random",
        max_memory_gib: float = 24.0,
        sample: bool = False,
        progress: bool = True,
        n_cpu: int = 1,
        method: str = "auto",
        exact_max_n: int = 25_000,
        clara_sample: int = 4_000,
        clara_draws: int = 5,
    ) -> None:
        """Args:
        max_iter: FasterPAM's iteration limit.
        init: FasterPAM's initialisation: "random" (seeded from rng), "build" or "first".
        max_memory_gib: memory the float32 matrix may take; bounds N (method exact).
        sample: beyond the bound, run on a random sample of the largest N that fits
            instead of refusing (method exact).
        progress: show a progress bar while the matrix is computed.
        n_cpu: FasterPAM's threads (1: sequential, reproducible and safe under parallel
            Hydra jobs; -1: all cores, the package's parallel variant).
        method: "exact" (the full matrix), "clara" (samples), or "auto": exact up to
            ``exact_max_n`` candidates, CLARA above.
        exact_max_n: the largest N that ``auto`` runs exactly (the full matrix of 25,000
            candidates takes 2.5 GB and about 90 s here).
        clara_sample: candidates per CLARA sample.
        clara_draws: CLARA samples drawn.
        """
        if init not in ("random", "build", "first"):
            raise ConfigError(f"selector.init must be random, build or first, got {init!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter <= 0:
            raise ConfigError(f"selector.max_iter must be a whole number > 0, got {max_iter!r}")
        if not isinstance(max_memory_gib, int | float) or not max_memory_gib > 0:
            raise ConfigError(f"selector.max_memory_gib must be > 0, got {max_memory_gib!r}")
        if method not in ("auto", "exact", "clara"):
            raise ConfigError(f"selector.method must be auto, exact or clara, got {method!r}")
        for name, value in (
            ("exact_max_n", exact_max_n),
            ("clara_sample", clara_sample),
            ("clara_draws", clara_draws),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ConfigError(f"selector.{name} must be a whole number > 0, got {value!r}")
        self.max_iter = max_iter
        self.init = init
        self.max_memory_gib = float(max_memory_gib)
        self.sample = bool(sample)
        if isinstance(n_cpu, bool) or not isinstance(n_cpu, int) or n_cpu == 0 or n_cpu < -1:
            raise ConfigError(f"selector.n_cpu must be -1 or a whole number > 0, got {n_cpu!r}")
        self.progress = progress
        self.n_cpu = n_cpu
        self.method = method
        self.exact_max_n = exact_max_n
        self.clara_sample = clara_sample
        self.clara_draws = clara_draws
        self.last_info: dict[str, Any] = {}

    def select(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        rng = rng if rng is not None else np.random.default_rng(0)
        n = len(candidates)
        check_k(k, n)
        if self.method == "clara" or (self.method == "auto" and n > self.exact_max_n):
            return self._clara(primitives, candidates, distance, k, rng)
        return self._exact(primitives, candidates, distance, k, rng)

    def _exact(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        import time

        kmedoids = _import_kmedoids()
        n = len(candidates)
        budget = self.max_memory_gib
        memory = physical_memory_gib()
        bound = "max_memory_gib"
        if memory is not None and 0.9 * memory < budget:
            budget, bound = 0.9 * memory, f"90% of this machine's {memory:.0f} GiB"
        limit = kmedoids_max_n(budget)
        pool = np.arange(n, dtype=np.int64)
        if n > limit:
            if not self.sample:
                raise MacrolabError(
                    f"kmedoids over {n:,} candidates needs a {n:,} x {n:,} float32 matrix "
                    f"({4 * n * n / BYTES_PER_GIB:.1f} GiB > {budget:.1f} GiB, {bound}); "
                    f"it fits up to N={limit:,}: lower eps_duration_ms, raise "
                    "selector.max_memory_gib, set selector.sample=true, use "
                    "selector.method=clara, or use selector=maximin"
                )
            pool = np.sort(rng.choice(n, size=limit, replace=False)).astype(np.int64)
            check_k(k, len(pool))
        spans = Spans.from_candidates(primitives, candidates.subset(pool))
        started = time.perf_counter()
        matrix = distance.matrix(spans, dtype=np.float32, progress=self.progress)
        matrix_s = time.perf_counter() - started
        seed = int(rng.integers(0, 2**31 - 1))
        started = time.perf_counter()
        result = kmedoids.fasterpam(
            matrix, k, max_iter=self.max_iter, init=self.init, random_state=seed, n_cpu=self.n_cpu
        )
        fasterpam_s = time.perf_counter() - started
        medoids = np.asarray(result.medoids, dtype=np.int64)
        self.last_info = {
            "n": len(pool),
            "sampled": len(pool) < n,
            "loss": float(result.loss),
            "matrix_s": matrix_s,
            "fasterpam_s": fasterpam_s,
        }
        return pool[medoids]

    def _clara(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        import time

        kmedoids = _import_kmedoids()
        n = len(candidates)
        size = max(min(n, self.clara_sample), k)
        every = Spans.from_candidates(primitives, candidates)
        best: np.ndarray | None = None
        best_loss = math.inf
        seconds = {"matrix_s": 0.0, "fasterpam_s": 0.0, "loss_s": 0.0}
        for _ in range(self.clara_draws if size < n else 1):
            if best is None:
                sample = np.sort(rng.choice(n, size=size, replace=False))
            else:  # the best medoids so far, and fresh candidates
                others = np.setdiff1d(np.arange(n, dtype=np.int64), best, assume_unique=True)
                sample = np.sort(
                    np.concatenate([best, rng.choice(others, size=size - k, replace=False)])
                )
            sample = sample.astype(np.int64)
            spans = Spans.from_candidates(primitives, candidates.subset(sample))
            started = time.perf_counter()
            matrix = distance.matrix(spans, dtype=np.float32, progress=False)
            seconds["matrix_s"] += time.perf_counter() - started
            started = time.perf_counter()
            seed = int(rng.integers(0, 2**31 - 1))
            if best is None:
                start, seed_or_none = k, seed
            else:  # from the best medoids so far (FasterPAM then takes no seed)
                start, seed_or_none = np.searchsorted(sample, best).astype(np.int64), None
            result = kmedoids.fasterpam(
                matrix,
                start,
                max_iter=self.max_iter,
                init=self.init,
                random_state=seed_or_none,
                n_cpu=self.n_cpu,
            )
            seconds["fasterpam_s"] += time.perf_counter() - started
            del matrix
            medoids = sample[np.asarray(result.medoids, dtype=np.int64)]
            started = time.perf_counter()
            loss = medoid_loss(every, distance, medoids)
            seconds["loss_s"] += time.perf_counter() - started
            if loss < best_loss:
                best, best_loss = np.sort(medoids), loss
                chosen = medoids
        self.last_info = {
            "method": "clara",
            "n": n,
            "sample": size,
            "draws": self.clara_draws if size < n else 1,
            "loss": best_loss,
            **seconds,
        }
        return np.asarray(chosen, dtype=np.int64)
