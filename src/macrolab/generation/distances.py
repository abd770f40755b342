"""Distances between macro-actions (registry ``distance``): the paper's Diff (Eq. 3-4), DTW.

A macro is a run-length series: primitive ``p`` holds the movement vector ``movements[p]``
for ``duration_ms[p]`` ms. Distances are measured in ticks of :data:`macrolab.units.TICK_MS`
(a primitive of ``d`` ms counts ``d / 20`` ticks, exactly).

Built-ins:

- ``diff`` (Eq. 4): the Euclidean distance between the two tick series zero-padded to the same
  length (squared differences over the common duration, plus the squares of the longer macro's
  remaining ticks, square-rooted; Eq. 4's upper bound ``d_j`` is read as ``d_k``). Computed
  exactly on the run-length form by merging the two breakpoint lists, O(n_a + n_b), in integer
  ms, never by expanding ticks. It is a metric on tick series (so Maximin's 2-approximation of
  the k-center radius holds).
- ``dtw``: dynamic time warping on the tick series (each primitive expanded to
  ``ms_to_ticks(duration_ms)`` ticks), squared Euclidean local cost, square root of the best
  path's total. It forgives a macro for doing the same thing a little earlier or later, or
  holding a movement a little longer. O(T_a * T_b) per pair (T = ticks), optionally restricted
  to a Sakoe-Chiba band of ``window_ticks``.

The protocol (what a selector calls, what a plugin implements)
--------------------------------------------------------------
Candidates reach a distance as :class:`Spans`: the shared run-length arrays
``movements: float32[P, M]``, ``duration_ms: int64[P]`` and the spans ``start: int64[N]``,
``stop: int64[N]`` (span ``i`` is rows ``start[i]:stop[i]``). A distance is an object with::

    pair(a_movements: float32[n_a, M], a_duration_ms: int64[n_a],
         b_movements: float32[n_b, M], b_duration_ms: int64[n_b]) -> float
    one_to_all(spans: Spans, i: int) -> float64[N]      # distance from span i to every span
    matrix(spans: Spans, *, dtype=np.float32, progress=False) -> ndarray[N, N]  # symmetric
    update_nearest(spans: Spans, i: int, nearest: float64[N]) -> None  # optional, see below

Subclass :class:`Distance` and provide just one of:

- ``pair_kernel``: a ``numba.njit`` function with the ``pair`` signature above. The base class
  then runs ``one_to_all`` and ``matrix`` as compiled loops over the spans (fast), or
- ``pair``: a plain Python method (works everywhere, one Python call per pair: slow at scale).

``update_nearest`` is Maximin's step, ``nearest = min(nearest, one_to_all(spans, i))`` in place;
the base class does exactly that; ``diff`` fuses it into one compiled loop, and ``dtw`` adds
early abandoning (a candidate's warping stops once its cost certainly exceeds ``nearest[j]``),
with results identical to the plain minimum.
Override ``fill_row(spans, i, first, out)`` (distances from span ``i`` to spans
``first..N-1`` into ``out[first:]``) with your own compiled loop only if you want the last bit of
speed, as ``diff`` and ``dtw`` do. Register with ``@register("distance", "<name>")`` and ship
``conf/distance/<name>.yaml`` (``name: <name>`` plus the constructor's parameters).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np

from macrolab.compiling import announce
from macrolab.generation.candidates import Candidates
from macrolab.primitives import Primitives
from macrolab.registry import register
from macrolab.units import TICK_MS

announce()  # one line on stderr if this process compiles a kernel


@dataclass(frozen=True)
class Spans:
    """Candidate spans over shared run-length arrays (what distances and selectors use).

    Attributes:
        movements: float32[P, M], C-contiguous.
        duration_ms: int64[P].
        start: int64[N], first row of each span.
        stop: int64[N], one past its last row.
    """

    movements: np.ndarray
    duration_ms: np.ndarray
    start: np.ndarray
    stop: np.ndarray

    @classmethod
    def from_candidates(cls, primitives: Primitives, candidates: Candidates) -> Spans:
        """The spans of ``candidates`` over ``primitives`` (no copy of the primitives' rows)."""
        return cls(
            np.ascontiguousarray(primitives.movements, dtype=np.float32),
            np.ascontiguousarray(primitives.duration_ms, dtype=np.int64),
            np.ascontiguousarray(candidates.start, dtype=np.int64),
            np.ascontiguousarray(candidates.stop, dtype=np.int64),
        )

    def __len__(self) -> int:
        return len(self.start)

    def span(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Movements and durations of span ``i`` (views)."""
        a, b = int(self.start[i]), int(self.stop[i])
        return self.movements[a:b], self.duration_ms[a:b]


class Distance:
    """Base class of distances between run-length macros; see the module docstring."""

    #: Optional numba-compiled ``pair`` (same signature); enables the compiled batch loops.
    pair_kernel: ClassVar[Callable[..., float] | None] = None

    def pair(
        self,
        a_movements: np.ndarray,
        a_duration_ms: np.ndarray,
        b_movements: np.ndarray,
        b_duration_ms: np.ndarray,
    ) -> float:
        """The distance between two macros given as run-length arrays."""
        kernel = type(self).pair_kernel
        if kernel is None:
            raise NotImplementedError(f"{type(self).__name__} defines neither pair nor pair_kernel")
        return float(
            kernel(
                np.ascontiguousarray(a_movements, dtype=np.float32),
                np.ascontiguousarray(a_duration_ms, dtype=np.int64),
                np.ascontiguousarray(b_movements, dtype=np.float32),
                np.ascontiguousarray(b_duration_ms, dtype=np.int64),
            )
        )

    def fill_row(self, spans: Spans, i: int, first: int, out: np.ndarray) -> None:
        """``out[j] = distance(span i, span j)`` for ``j`` in ``first..N-1``."""
        kernel = type(self).pair_kernel
        if kernel is not None:
            _generic_fill_row(
                kernel, spans.movements, spans.duration_ms, spans.start, spans.stop, i, first, out
            )
            return
        a_movements, a_duration = spans.span(i)
        for j in range(first, len(spans)):
            b_movements, b_duration = spans.span(j)
            out[j] = self.pair(a_movements, a_duration, b_movements, b_duration)

    def one_to_all(self, spans: Spans, i: int) -> np.ndarray:
        """float64[N]: the distance from span ``i`` to every span."""
        out = np.empty(len(spans), np.float64)
        self.fill_row(spans, int(i), 0, out)
        return out

    def update_nearest(self, spans: Spans, i: int, nearest: np.ndarray) -> None:
        """``nearest = minimum(nearest, one_to_all(spans, i))`` in place (Maximin's step).

        Compiled distances may skip a candidate as soon as its distance is certainly above
        ``nearest[j]`` (early abandoning); the result must equal the plain minimum exactly.
        """
        np.minimum(nearest, self.one_to_all(spans, i), out=nearest)

    def matrix(
        self, spans: Spans, *, dtype: Any = np.float32, progress: bool = False
    ) -> np.ndarray:
        """The symmetric N x N matrix of distances (upper triangle computed, then mirrored)."""
        n = len(spans)
        result = np.zeros((n, n), dtype=dtype)
        row = np.empty(n, np.float64)
        bar = _progress(n, "distance matrix", progress)
        for i in range(n):
            self.fill_row(spans, i, i + 1, row)
            result[i, i + 1 :] = row[i + 1 :]
            if bar is not None and (i % 256 == 255 or i == n - 1):
                bar.update(min(256, i + 1 - bar.n))
        if bar is not None:
            bar.close()
        _mirror_upper_triangle(result)
        return result


@numba.njit(cache=True)
def _mirror_upper_triangle(matrix):  # pragma: no cover - compiled
    """Copy the upper triangle onto the lower, in cache-sized blocks (no index arrays)."""
    n = matrix.shape[0]
    block = 64
    for i0 in range(0, n, block):
        for j0 in range(i0, n, block):
            for i in range(i0, min(i0 + block, n)):
                for j in range(max(j0, i + 1), min(j0 + block, n)):
                    matrix[j, i] = matrix[i, j]


def _progress(total: int, label: str, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total, desc=label, unit="row", leave=False, delay=2.0, disable=None
    )  # no \r in logs


# not cache=True: it takes a plugin's compiled kernel as an argument, which numba cannot cache
@numba.njit
def _generic_fill_row(kernel, movements, duration, start, stop, i, first, out):  # pragma: no cover
    a0, a1 = start[i], stop[i]
    for j in range(first, len(start)):
        out[j] = kernel(
            movements[a0:a1],
            duration[a0:a1],
            movements[start[j] : stop[j]],
            duration[start[j] : stop[j]],
        )


# --- diff (Eq. 4) ---------------------------------------------------------------------------


@numba.njit(cache=True, inline="always")
def _diff_core(am, ad, a0, a1, bm, bd, b0, b1, limit):  # pragma: no cover - compiled
    """Squared Eq. 4 in ms-weighted units: sum over the merged breakpoints of dt * |a - b|^2.

    Stops early, returning a value > ``limit``, once the (only growing) sum exceeds it.
    """
    n_moves = am.shape[1]
    total = 0.0
    i, j = a0, b0
    left_a = ad[i]
    left_b = bd[j]
    while i < a1 and j < b1:
        dt = min(left_a, left_b)
        s = 0.0
        for m in range(n_moves):
            x = np.float64(am[i, m]) - np.float64(bm[j, m])
            s += x * x
        total += dt * s
        if total > limit:
            return total
        left_a -= dt
        left_b -= dt
        if left_a == 0:
            i += 1
            if i < a1:
                left_a = ad[i]
        if left_b == 0:
            j += 1
            if j < b1:
                left_b = bd[j]
    # The longer macro's remaining ticks against zero padding (Eq. 4's second and third sums);
    # the merge above has used up at least one of the two.
    if i < a1:
        return _padded_tail(am, ad, i, a1, left_a, total, limit)
    return _padded_tail(bm, bd, j, b1, left_b, total, limit)


@numba.njit(cache=True, inline="always")
def _padded_tail(moves, durations, i, stop, left, total, limit):  # pragma: no cover - compiled
    """Add ``dt * |m|^2`` for primitives ``i..stop`` (``left`` ms remain of ``i``) to ``total``."""
    n_moves = moves.shape[1]
    while i < stop:
        s = 0.0
        for m in range(n_moves):
            x = np.float64(moves[i, m])
            s += x * x
        total += left * s
        if total > limit:
            return total
        i += 1
        if i < stop:
            left = durations[i]
    return total


@numba.njit(cache=True)
def diff_pair(a_movements, a_duration_ms, b_movements, b_duration_ms):  # pragma: no cover
    """Eq. 4 between two run-length macros, in tick units (compiled)."""
    total = _diff_core(
        a_movements, a_duration_ms, 0, len(a_duration_ms),
        b_movements, b_duration_ms, 0, len(b_duration_ms), np.inf,
    )  # fmt: skip
    return math.sqrt(total / TICK_MS)


@numba.njit(cache=True)
def _diff_fill_row(movements, duration, start, stop, i, first, out):  # pragma: no cover
    a0, a1 = start[i], stop[i]
    for j in range(first, len(start)):
        total = _diff_core(
            movements, duration, a0, a1, movements, duration, start[j], stop[j], np.inf
        )
        out[j] = math.sqrt(total / TICK_MS)


# Early abandoning compares squared sums against the bound widened by this factor, so a
# candidate is skipped only when its distance is certainly above its current nearest distance:
# the result is identical to the unbounded computation.
_ABANDON_SLACK = 1.0 + 1e-9


@numba.njit(cache=True)
def _diff_update_nearest(movements, duration, start, stop, i, nearest):  # pragma: no cover
    # Fused with the minimum, no early abandoning: Diff's merge is so short that a bound check
    # in its loop costs more than it saves (measured: 2-3x slower at 200,000 candidates).
    a0, a1 = start[i], stop[i]
    for j in range(len(start)):
        total = _diff_core(
            movements, duration, a0, a1, movements, duration, start[j], stop[j], np.inf
        )
        d = math.sqrt(total / TICK_MS)
        if d < nearest[j]:
            nearest[j] = d


# Maximin's step (below) skips a candidate only when a bound says its distance is at least its
# current nearest distance with this much to spare, far beyond the rounding of a float64 sum
# (~1e-14 relative): every distance that can lower a nearest one is computed by the exact merge,
# so the selection is identical to the plain running minimum, bit for bit.
_PRUNE_SLACK = 1.0 + 1e-7
#: the bound on the rounding of the inner-product form, relative to |a|^2 + |b|^2
_EXPANSION_ERROR = 1e-9


@numba.njit(cache=True)
def _energy_prefix(movements, duration):  # pragma: no cover - compiled
    """float64[P + 1]: cumulative ``dt * |m|^2`` (ms-weighted), so a span's squared norm (its
    squared Diff to the empty macro) is a difference of two entries."""
    out = np.zeros(len(duration) + 1)
    for p in range(len(duration)):
        s = 0.0
        for m in range(movements.shape[1]):
            x = np.float64(movements[p, m])
            s += x * x
        out[p + 1] = out[p] + duration[p] * s
    return out


@numba.njit(cache=True)
def _integral_table(movements, duration, a0, a1):  # pragma: no cover - compiled
    """float64[T + 1, M]: the integral of span ``a0:a1``'s movements from 0 to ``t`` ms."""
    total = 0
    for p in range(a0, a1):
        total += duration[p]
    n_moves = movements.shape[1]
    table = np.zeros((total + 1, n_moves))
    t = 0
    for p in range(a0, a1):
        for dt in range(1, duration[p] + 1):
            for m in range(n_moves):
                table[t + dt, m] = table[t, m] + dt * np.float64(movements[p, m])
        t += duration[p]
    return table


@numba.njit(cache=True, inline="always")
def _cross(movements, duration, b0, b1, table):  # pragma: no cover - compiled
    """The inner product (ms-weighted) of span ``b0:b1`` with the span tabulated in ``table``."""
    end = table.shape[0] - 1
    cross = 0.0
    t = 0
    for p in range(b0, b1):
        if t >= end:
            break
        u = min(t + duration[p], end)
        for m in range(movements.shape[1]):
            cross += np.float64(movements[p, m]) * (table[u, m] - table[t, m])
        t = u
    return cross


@numba.njit(cache=True)
def _diff_maximin_step(
    movements, duration, start, stop, energy, chosen, step, nearest, owner, taken
):  # pragma: no cover - compiled
    """Maximin's step: fold centre ``chosen[step]`` into ``nearest``; return the next pick.

    Two exact filters before the exact merge (``_diff_core``), which only the candidates whose
    nearest distance may drop (a few percent) reach:

    - the triangle inequality: ``owner[j]`` is the step whose centre is nearest to ``j``; with
      ``c`` the new centre and ``a`` that one, ``d(c, j) >= d(c, a) - d(a, j)``, so when
      ``d(c, a) >= 2 nearest[j]``, ``j`` cannot change (Elkan's bound);
    - the inner-product form ``|c - j|^2 = |c|^2 + |j|^2 - 2 <c, j>``: the squared norms are
      prefix differences (``energy``) and ``<c, j>`` is one table lookup per primitive of
      ``j`` (``_integral_table``), several times cheaper than the merge; ``j`` is skipped when
      this value, less a bound on its rounding, is still above ``nearest[j]``.

    Returns the untaken candidate with the largest nearest distance, the lowest index among
    ties (``np.argmax``'s rule).
    """
    i = chosen[step]
    a0, a1 = start[i], stop[i]
    centre = np.empty(step)  # half the distance from the new centre to each earlier one
    for s in range(step):
        c = chosen[s]
        total = _diff_core(
            movements, duration, a0, a1, movements, duration, start[c], stop[c], np.inf
        )
        centre[s] = 0.5 * math.sqrt(total / TICK_MS) / _PRUNE_SLACK
    table = _integral_table(movements, duration, a0, a1)
    energy_c = energy[a1] - energy[a0]
    best = -1
    best_score = -1.0
    for j in range(len(start)):
        nj = nearest[j]
        if centre[owner[j]] <= nj:
            b0, b1 = start[j], stop[j]
            both = energy_c + energy[b1] - energy[b0]
            fast = both - 2.0 * _cross(movements, duration, b0, b1, table)
            if fast - _EXPANSION_ERROR * both <= nj * nj * TICK_MS * _PRUNE_SLACK:
                total = _diff_core(movements, duration, a0, a1, movements, duration, b0, b1, np.inf)
                d = math.sqrt(total / TICK_MS)
                if d < nj:
                    nearest[j] = d
                    owner[j] = step
                    nj = d
        if nj > best_score and not taken[j]:
            best = j
            best_score = nj
    return best


@register("distance", "diff")
class Diff(Distance):
    """The paper's Diff (Eq. 4): Euclidean distance of zero-padded tick series, run-length exact."""

    pair_kernel = diff_pair

    def fill_row(self, spans: Spans, i: int, first: int, out: np.ndarray) -> None:
        _diff_fill_row(
            spans.movements, spans.duration_ms, spans.start, spans.stop, int(i), int(first), out
        )

    def update_nearest(self, spans: Spans, i: int, nearest: np.ndarray) -> None:
        _diff_update_nearest(
            spans.movements, spans.duration_ms, spans.start, spans.stop, int(i), nearest
        )

    def maximin_step(
        self,
        spans: Spans,
        chosen: np.ndarray,
        step: int,
        nearest: np.ndarray,
        owner: np.ndarray,
        taken: np.ndarray,
    ) -> int:
        """Maximin's step (see ``_diff_maximin_step``): fold the centre ``chosen[step]`` into
        ``nearest`` (and ``owner``) and return the next pick; every candidate whose nearest
        distance could drop gets the exact merge, the others are skipped by two bounds."""
        memo = self.__dict__.get("_energy")
        if memo is None or memo[0] is not spans:  # once per selection, not per step
            memo = (spans, _energy_prefix(spans.movements, spans.duration_ms))
            self.__dict__["_energy"] = memo
        return int(
            _diff_maximin_step(
                spans.movements, spans.duration_ms, spans.start, spans.stop, memo[1],
                chosen, int(step), nearest, owner, taken,
            )
        )  # fmt: skip


def diff_ticks(a_ticks: np.ndarray, b_ticks: np.ndarray) -> float:
    """Eq. 4 literally, on tick series ``float[T, M]``: the test oracle for :class:`Diff`."""
    t = max(len(a_ticks), len(b_ticks))
    m = a_ticks.shape[1] if len(a_ticks) else b_ticks.shape[1]
    padded_a = np.zeros((t, m))
    padded_b = np.zeros((t, m))
    padded_a[: len(a_ticks)] = a_ticks
    padded_b[: len(b_ticks)] = b_ticks
    common = min(len(a_ticks), len(b_ticks))
    total = float(((padded_a[:common] - padded_b[:common]) ** 2).sum())
    total += float((padded_a[common:] ** 2).sum()) + float((padded_b[common:] ** 2).sum())
    return math.sqrt(total)


# --- dtw ------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _tick_counts(duration, a0, a1):  # pragma: no cover
    total = 0
    for p in range(a0, a1):
        total += max(1, int(np.rint(duration[p] / TICK_MS)))
    return total


@numba.njit(cache=True)
def _fill_segments(duration, a0, a1, seg):  # pragma: no cover
    """seg[t] = the primitive (0-based within the span) holding tick t; returns the tick count."""
    t = 0
    for p in range(a0, a1):
        for _ in range(max(1, int(np.rint(duration[p] / TICK_MS)))):
            seg[t] = p - a0
            t += 1
    return t


@numba.njit(cache=True)
def _segment_costs(am, a0, a1, bm, b0, b1, table):  # pragma: no cover
    """table[x, y] = |a_x - b_y|^2: every tick pair's local cost, once per primitive pair."""
    n_moves = am.shape[1]
    for x in range(a1 - a0):
        for y in range(b1 - b0):
            cost = 0.0
            for m in range(n_moves):
                d = np.float64(am[a0 + x, m]) - np.float64(bm[b0 + y, m])
                cost += d * d
            table[x, y] = cost


@numba.njit(cache=True)
def _dtw_core(table, a_seg, ta, b_seg, tb, window, prev, cur, limit):  # pragma: no cover
    """DTW over tick series given as primitive lookups into ``table``; ``window < 0``: no band.

    Returns inf as soon as every path's cost so far exceeds ``limit`` (squared units): each
    path crosses every row, and costs only grow.
    """
    inf = np.inf
    for jj in range(tb + 1):
        prev[jj] = inf
    prev[0] = 0.0
    cur[0] = inf
    if window < 0:  # the common case, kept free of band arithmetic (2-3x faster)
        for ii in range(1, ta + 1):
            pa = a_seg[ii - 1]
            row_min = inf
            for jj in range(1, tb + 1):
                best = prev[jj - 1]
                if prev[jj] < best:
                    best = prev[jj]
                if cur[jj - 1] < best:
                    best = cur[jj - 1]
                value = table[pa, b_seg[jj - 1]] + best
                cur[jj] = value
                if value < row_min:
                    row_min = value
            if row_min > limit:
                return inf
            for jj in range(1, tb + 1):
                prev[jj] = cur[jj]
            prev[0] = inf
        return math.sqrt(prev[tb])
    w = max(window, abs(ta - tb))
    for ii in range(1, ta + 1):
        lo = max(1, ii - w)
        hi = min(tb, ii + w)
        for jj in range(1, tb + 1):
            cur[jj] = inf
        pa = a_seg[ii - 1]
        row_min = inf
        for jj in range(lo, hi + 1):
            best = prev[jj - 1]
            if prev[jj] < best:
                best = prev[jj]
            if cur[jj - 1] < best:
                best = cur[jj - 1]
            value = table[pa, b_seg[jj - 1]] + best
            cur[jj] = value
            if value < row_min:
                row_min = value
        if row_min > limit:
            return inf
        for jj in range(1, tb + 1):
            prev[jj] = cur[jj]
        prev[0] = inf
    return math.sqrt(prev[tb])


@numba.njit(cache=True)
def dtw_pair(a_movements, a_duration_ms, b_movements, b_duration_ms, window=-1):  # pragma: no cover
    """DTW between two run-length macros on their tick series (compiled)."""
    na, nb = len(a_duration_ms), len(b_duration_ms)
    ta = _tick_counts(a_duration_ms, 0, na)
    tb = _tick_counts(b_duration_ms, 0, nb)
    a_seg = np.empty(ta, np.int64)
    b_seg = np.empty(tb, np.int64)
    _fill_segments(a_duration_ms, 0, na, a_seg)
    _fill_segments(b_duration_ms, 0, nb, b_seg)
    table = np.empty((na, nb))
    _segment_costs(a_movements, 0, na, b_movements, 0, nb, table)
    prev = np.empty(tb + 1)
    cur = np.empty(tb + 1)
    return _dtw_core(table, a_seg, ta, b_seg, tb, window, prev, cur, np.inf)


@numba.njit(cache=True)
def _dtw_row(movements, duration, start, stop, i, first, window, out, nearest):  # pragma: no cover
    """out[j] = dtw(i, j) for j >= first; or, given ``nearest`` (len N), lower it in place."""
    n = len(start)
    longest = 0
    widest = 0
    for j in range(n):
        longest = max(longest, _tick_counts(duration, start[j], stop[j]))
        widest = max(widest, stop[j] - start[j])
    a_seg = np.empty(longest, np.int64)
    b_seg = np.empty(longest, np.int64)
    prev = np.empty(longest + 1)
    cur = np.empty(longest + 1)
    table = np.empty((widest, widest))
    bounded = len(nearest) == n
    ta = _fill_segments(duration, start[i], stop[i], a_seg)
    for j in range(first, n):
        limit = np.inf
        if bounded:
            bound = nearest[j]
            if bound == 0.0:
                continue
            limit = bound * bound * _ABANDON_SLACK
        tb = _fill_segments(duration, start[j], stop[j], b_seg)
        _segment_costs(movements, start[i], stop[i], movements, start[j], stop[j], table)
        d = _dtw_core(table, a_seg, ta, b_seg, tb, window, prev, cur, limit)
        if bounded:
            if d < nearest[j]:
                nearest[j] = d
        else:
            out[j] = d


_NO_NEAREST = np.zeros(0)


@register("distance", "dtw")
class DTW(Distance):
    """Dynamic time warping on the tick series: tolerant of timing differences."""

    def __init__(self, window_ticks: int | None = None) -> None:
        """Args:
        window_ticks: Sakoe-Chiba band half-width in ticks (widened to the length
            difference when needed); None for unconstrained warping.
        """
        if window_ticks is not None and (
            isinstance(window_ticks, bool) or not isinstance(window_ticks, int) or window_ticks < 0
        ):
            from macrolab.errors import ConfigError

            raise ConfigError(
                f"distance.window_ticks must be null or a whole number >= 0, got {window_ticks!r}"
            )
        self.window_ticks = window_ticks
        self._window = -1 if window_ticks is None else int(window_ticks)

    def pair(
        self,
        a_movements: np.ndarray,
        a_duration_ms: np.ndarray,
        b_movements: np.ndarray,
        b_duration_ms: np.ndarray,
    ) -> float:
        return float(
            dtw_pair(
                np.ascontiguousarray(a_movements, dtype=np.float32),
                np.ascontiguousarray(a_duration_ms, dtype=np.int64),
                np.ascontiguousarray(b_movements, dtype=np.float32),
                np.ascontiguousarray(b_duration_ms, dtype=np.int64),
                self._window,
            )
        )

    def fill_row(self, spans: Spans, i: int, first: int, out: np.ndarray) -> None:
        _dtw_row(
            spans.movements,
            spans.duration_ms,
            spans.start,
            spans.stop,
            int(i),
            int(first),
            self._window,
            out,
            _NO_NEAREST,
        )

    def update_nearest(self, spans: Spans, i: int, nearest: np.ndarray) -> None:
        _dtw_row(
            spans.movements,
            spans.duration_ms,
            spans.start,
            spans.stop,
            int(i),
            0,
            self._window,
            nearest,
            nearest,
        )
