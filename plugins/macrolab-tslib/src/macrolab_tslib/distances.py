"""Distance ``tslib_dtw``: dynamic time warping by dtaidistance, a maintained C library.

The built-in ``dtw`` is macrolab's own numba DTW. This one hands the tick series to
`dtaidistance <https://dtaidistance.readthedocs.io>`_ (``dtw_ndim``, dependent multivariate DTW,
squared Euclidean local cost, square root of the best path's total: the same definition), and
adds what that library offers on top:

- ``psi_ticks``: psi-relaxation (Silva et al., 2016): up to ``psi_ticks`` ticks at the start
  and end of either series may be skipped for free, so two macros that do the same thing but
  begin or end at a different phase of it are close;
- ``penalty``: a cost added to every warping step off the diagonal (0 = classic DTW);
- ``matrix()`` through ``distance_matrix_fast`` (C, optionally OpenMP-parallel), which is what
  the ``kmedoids`` selector asks for.

Band: ``window_ticks`` lets the path stray up to that many ticks from the diagonal, as in the
built-in ``dtw`` (it is passed to dtaidistance as ``window_ticks + 1``, its convention). For
series of unequal length dtaidistance keeps the band around both diagonals of the rectangle,
where the built-in widens a symmetric band to the length difference, so the two agree exactly
when unconstrained or when the lengths are equal, and may differ slightly otherwise.

This is the plain-Python route of the distance protocol (:class:`macrolab.protocols.Distance`):
it subclasses :class:`macrolab.generation.distances.Distance` and implements ``pair`` and
``fill_row`` in Python, each row being two calls into dtaidistance's C block loop over the
candidates' tick series (expanded once per set of candidates and kept), so Maximin's K rows
cost about what the built-in numba ``dtw`` costs.
"""

from __future__ import annotations

import logging
import weakref
from typing import Any

import numpy as np
from dtaidistance import dtw_ndim
from macrolab.errors import ConfigError
from macrolab.generation.distances import Distance, Spans
from macrolab.registry import register
from macrolab.units import ms_to_ticks

#: Rows of the distance matrix per call into dtaidistance (progress granularity).
MATRIX_BLOCK_ROWS = 256

# dtaidistance logs two INFO lines per call ("Computing distances"); under Hydra's logging
# (root at INFO) that would be two lines per Maximin row in every job's log.
logging.getLogger("be.kuleuven.dtai.distance").setLevel(logging.WARNING)


def tick_series(movements: np.ndarray, duration_ms: np.ndarray) -> np.ndarray:
    """float64[T, M]: each primitive's movements repeated for its ticks (at least one each).

    Ticks are ``macrolab.units.ms_to_ticks`` of each duration, the executor's rounding, so the
    series is what the car would actually be fed.
    """
    ticks = np.atleast_1d(ms_to_ticks(np.asarray(duration_ms)))
    return np.ascontiguousarray(np.repeat(np.asarray(movements, np.float64), ticks, axis=0))


@register("distance", "tslib_dtw")
class TslibDTW(Distance):
    """DTW on the tick series by dtaidistance (C), with psi-relaxation and a step penalty."""

    def __init__(
        self,
        window_ticks: int | None = None,
        psi_ticks: int = 0,
        penalty: float = 0.0,
        parallel: bool = False,
    ) -> None:
        """Args:
        window_ticks: Sakoe-Chiba band half-width in ticks; None for unconstrained warping.
        psi_ticks: ticks at either end of either series that may be skipped at no cost.
        penalty: cost added to each non-diagonal warping step.
        parallel: let ``matrix()`` use dtaidistance's OpenMP threads (all cores).
        """
        for key, value in (("window_ticks", window_ticks), ("psi_ticks", psi_ticks)):
            if value is None and key == "window_ticks":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"distance.{key} must be a whole number >= 0, got {value!r}")
        if isinstance(penalty, bool) or not isinstance(penalty, int | float) or not penalty >= 0:
            raise ConfigError(f"distance.penalty must be a number >= 0, got {penalty!r}")
        self.window_ticks = window_ticks
        self.psi_ticks = int(psi_ticks)
        self.penalty = float(penalty)
        self.parallel = bool(parallel)
        self._cache: tuple[weakref.ref, weakref.ref, list[np.ndarray]] | None = None

    def options(self) -> dict[str, Any]:
        """The keyword arguments every dtaidistance call gets."""
        options: dict[str, Any] = {"use_c": True}
        if self.window_ticks is not None:
            options["window"] = self.window_ticks + 1
        if self.psi_ticks:
            options["psi"] = self.psi_ticks
        if self.penalty:
            options["penalty"] = self.penalty
        return options

    def pair(
        self,
        a_movements: np.ndarray,
        a_duration_ms: np.ndarray,
        b_movements: np.ndarray,
        b_duration_ms: np.ndarray,
    ) -> float:
        """DTW between two macros given as run-length arrays."""
        a = tick_series(a_movements, a_duration_ms)
        b = tick_series(b_movements, b_duration_ms)
        return float(dtw_ndim.distance(a, b, **self.options()))

    def fill_row(self, spans: Spans, i: int, first: int, out: np.ndarray) -> None:
        """``out[j]`` = DTW(span i, span j) for ``j >= first``, in two C calls.

        dtaidistance computes blocks of the upper triangle only, so the part left of the
        diagonal (``first <= j < i``) is read as the column block ``d(j, i)`` (DTW is
        symmetric) and the rest as the row block ``d(i, j)``, ``j > i``.
        """
        n = len(spans)
        i, first = int(i), int(first)
        series = self._series_of(spans)
        if first < i:
            out[first:i] = self._block(series, (first, i), (i, i + 1), spans)
        if first <= i:
            out[i] = 0.0
        lo = max(first, i + 1)
        if lo < n:
            out[lo:n] = self._block(series, (i, i + 1), (lo, n), spans)

    def matrix(
        self, spans: Spans, *, dtype: Any = np.float32, progress: bool = False
    ) -> np.ndarray:
        """The symmetric N x N DTW matrix, in C by ``distance_matrix_fast``.

        Computed in blocks of :data:`MATRIX_BLOCK_ROWS` rows of the upper triangle (so a
        progress bar can move and the compact buffers stay small), then mirrored.
        """
        n = len(spans)
        series = self._series_of(spans)
        result = np.zeros((n, n), dtype=dtype)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=n, desc="tslib_dtw matrix", unit="row", leave=False)
        for r0 in range(0, n, MATRIX_BLOCK_ROWS):
            r1 = min(n, r0 + MATRIX_BLOCK_ROWS)
            values = self._block(series, (r0, r1), (r0, n), spans)
            offset = 0
            for i in range(r0, r1):  # row-major over the block's upper triangle
                width = n - i - 1
                result[i, i + 1 :] = values[offset : offset + width]
                offset += width
            if bar is not None:
                bar.update(r1 - r0)
        if bar is not None:
            bar.close()
        upper = np.triu_indices(n, 1)
        result[upper[1], upper[0]] = result[upper]
        return result

    def _matrix_options(self) -> dict[str, Any]:
        options = self.options()
        options.pop("use_c")
        return options

    def _block(
        self,
        series: list[np.ndarray],
        rows: tuple[int, int],
        columns: tuple[int, int],
        spans: Spans,
    ) -> np.ndarray:
        values = dtw_ndim.distance_matrix_fast(
            series,
            ndim=spans.movements.shape[1],
            block=(rows, columns),
            compact=True,
            parallel=self.parallel,
            **self._matrix_options(),
        )
        return np.asarray(values, dtype=np.float64)

    def _series_of(self, spans: Spans) -> list[np.ndarray]:
        """The tick series of every span, expanded once per ``spans`` object and kept.

        Memory: every candidate's ticks, float64 (about 1 kB per 1.5 s driving candidate).
        """
        cached = self._cache
        if cached is not None and cached[0]() is spans.start and cached[1]() is spans.movements:
            return cached[2]
        series = [tick_series(*spans.span(j)) for j in range(len(spans))]
        self._cache = (weakref.ref(spans.start), weakref.ref(spans.movements), series)
        return series
