"""Diff (Eq. 4) against the literal tick oracle, its metric properties, DTW, the protocol."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.distances import DTW, Diff, Distance, Spans, diff_ticks
from macrolab.units import expand_to_ticks

from .conftest import random_primitives


def macro(movements, ticks):
    return np.asarray(movements, np.float32).reshape(len(ticks), -1), np.asarray(ticks) * 20


def oracle(a, b):
    return diff_ticks(expand_to_ticks(*a), expand_to_ticks(*b))


def oracle_ms(a, b):
    """Eq. 4 on a 1 ms grid, divided back to ticks: valid for any whole-ms durations."""
    ea = np.repeat(np.asarray(a[0], np.float64), a[1], axis=0)
    eb = np.repeat(np.asarray(b[0], np.float64), b[1], axis=0)
    return diff_ticks(ea, eb) / math.sqrt(20)


DIFF = Diff()

ADVERSARIAL = {
    "identical": (macro([[0.5, 0.2, 0]], [3]), macro([[0.5, 0.2, 0]], [3])),
    "same-series-other-split": (
        macro([[0.5, 0.2, 0]], [6]),
        macro([[0.5, 0.2, 0], [0.5, 0.2, 0]], [2, 4]),
    ),
    "prefix": (
        macro([[1, 0, 0], [0, 1, 0]], [2, 3]),
        macro([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [2, 3, 4]),
    ),
    "single-primitives": (macro([[-1, 1, 0]], [1]), macro([[1, 0, 1]], [1])),
    "very-long-hold": (macro([[0.1, 1, 0]], [100_000]), macro([[0.1, 1, 0], [-1, 0, 1]], [3, 7])),
    "both-long": (macro([[1, 1, 1]], [60_000]), macro([[-1, 0, 0]], [59_999])),
    "zeros-vs-nothing-pressed": (macro([[0, 0, 0]], [5]), macro([[0, 0, 0]], [50])),
}


@pytest.mark.parametrize("case", sorted(ADVERSARIAL), ids=sorted(ADVERSARIAL))
def test_diff_matches_tick_oracle_on_adversarial_inputs(case):
    a, b = ADVERSARIAL[case]
    expected = oracle(a, b)
    assert DIFF.pair(*a, *b) == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert DIFF.pair(*b, *a) == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_diff_on_identical_and_resplit_macros_is_exactly_zero():
    a, b = ADVERSARIAL["same-series-other-split"]
    assert DIFF.pair(*a, *b) == 0.0
    assert DIFF.pair(*a, *a) == 0.0


def test_prefix_distance_is_the_norm_of_the_tail():
    a, b = ADVERSARIAL["prefix"]
    assert DIFF.pair(*a, *b) == pytest.approx(math.sqrt(4.0))  # four ticks of brake = 1


@pytest.mark.parametrize("seed", range(20))
def test_diff_matches_tick_oracle_on_random_macros(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        na, nb = rng.integers(1, 8, 2)
        a = macro(rng.uniform(-1, 1, (na, 3)), rng.integers(1, 30, na))
        b = macro(rng.uniform(-1, 1, (nb, 3)), rng.integers(1, 30, nb))
        assert DIFF.pair(*a, *b) == pytest.approx(oracle(a, b), rel=1e-9, abs=1e-12)


def test_diff_is_exact_for_durations_that_are_not_whole_ticks():
    rng = np.random.default_rng(3)
    for _ in range(50):
        na, nb = rng.integers(1, 6, 2)
        a = (rng.uniform(-1, 1, (na, 3)).astype(np.float32), rng.integers(1, 90, na))
        b = (rng.uniform(-1, 1, (nb, 3)).astype(np.float32), rng.integers(1, 90, nb))
        assert DIFF.pair(*a, *b) == pytest.approx(oracle_ms(a, b), rel=1e-9, abs=1e-12)


def test_one_to_all_and_matrix_agree_with_pairs(rng):
    primitives = random_primitives(rng, 80, n_races=3)
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 600))
    for distance in (DIFF, DTW(), DTW(window_ticks=3)):
        matrix = distance.matrix(spans, dtype=np.float64)
        np.testing.assert_allclose(matrix, matrix.T)
        assert np.all(np.diag(matrix) == 0)
        for i in rng.integers(0, len(spans), 5):
            row = distance.one_to_all(spans, int(i))
            expected = [
                distance.pair(*spans.span(int(i)), *spans.span(j)) for j in range(len(spans))
            ]
            np.testing.assert_allclose(row, expected, rtol=1e-12)
            np.testing.assert_allclose(matrix[i], row, rtol=1e-12)


# --- metric properties (hypothesis) -------------------------------------------------------

movement = st.floats(-1, 1, allow_nan=False, width=32)
primitive = st.tuples(st.tuples(movement, movement, movement), st.integers(1, 4000))
macros = st.lists(primitive, min_size=1, max_size=6).map(
    lambda rows: (np.array([r[0] for r in rows], np.float32), np.array([r[1] for r in rows]))
)


@settings(max_examples=150, deadline=None)
@given(macros, macros)
def test_diff_symmetric_and_non_negative(a, b):
    d = DIFF.pair(*a, *b)
    assert d >= 0
    assert d == DIFF.pair(*b, *a)


@settings(max_examples=100, deadline=None)
@given(macros)
def test_diff_zero_on_identity(a):
    assert DIFF.pair(*a, *a) == 0.0


@settings(max_examples=200, deadline=None)
@given(macros, macros, macros)
def test_diff_triangle_inequality(a, b, c):
    ab, bc, ac = DIFF.pair(*a, *b), DIFF.pair(*b, *c), DIFF.pair(*a, *c)
    assert ac <= ab + bc + 1e-9 * (1 + ab + bc)


@settings(max_examples=60, deadline=None)
@given(macros, macros)
def test_diff_equals_ms_oracle(a, b):
    assert DIFF.pair(*a, *b) == pytest.approx(oracle_ms(a, b), rel=1e-7, abs=1e-9)


# --- dtw ----------------------------------------------------------------------------------


def dtw_oracle(a_ticks, b_ticks, window=None):
    """Textbook DTW, full matrix, squared local cost, square root of the path sum."""
    n, m = len(a_ticks), len(b_ticks)
    w = None if window is None else max(window, abs(n - m))
    cost = np.full((n + 1, m + 1), np.inf)
    cost[0, 0] = 0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if w is not None and abs(i - j) > w:
                continue
            local = float(((a_ticks[i - 1] - b_ticks[j - 1]) ** 2).sum())
            cost[i, j] = local + min(cost[i - 1, j], cost[i, j - 1], cost[i - 1, j - 1])
    return math.sqrt(cost[n, m])


@pytest.mark.parametrize("window", [None, 0, 2, 10])
def test_dtw_matches_textbook_oracle(window):
    rng = np.random.default_rng(7)
    distance = DTW(window_ticks=window)
    for _ in range(30):
        na, nb = rng.integers(1, 5, 2)
        a = macro(rng.uniform(-1, 1, (na, 3)), rng.integers(1, 8, na))
        b = macro(rng.uniform(-1, 1, (nb, 3)), rng.integers(1, 8, nb))
        expected = dtw_oracle(expand_to_ticks(*a), expand_to_ticks(*b), window)
        assert distance.pair(*a, *b) == pytest.approx(expected, rel=1e-9)


def test_dtw_forgives_timing_diff_does_not():
    early = macro([[0, 1, 0], [1, 1, 0], [0, 1, 0]], [5, 10, 20])
    late = macro([[0, 1, 0], [1, 1, 0], [0, 1, 0]], [8, 10, 17])
    assert DTW().pair(*early, *late) == 0.0
    assert DIFF.pair(*early, *late) > 2.0
    # with no warping allowed, DTW is Diff for series of the same length
    assert DTW(window_ticks=0).pair(*early, *late) == pytest.approx(DIFF.pair(*early, *late))


# --- the plugin protocol ------------------------------------------------------------------


@numba.njit
def _manhattan_kernel(am, ad, bm, bd):
    # L1 distance of the mean movement vectors (just a plugin-shaped example)
    total = 0.0
    for m in range(am.shape[1]):
        sa = 0.0
        for i in range(am.shape[0]):
            sa += am[i, m] * ad[i]
        sb = 0.0
        for j in range(bm.shape[0]):
            sb += bm[j, m] * bd[j]
        total += abs(sa / ad.sum() - sb / bd.sum())
    return total


class CompiledPlugin(Distance):
    pair_kernel = _manhattan_kernel


class PythonPlugin(Distance):
    def pair(self, a_movements, a_duration_ms, b_movements, b_duration_ms):
        return float(_manhattan_kernel(a_movements, a_duration_ms, b_movements, b_duration_ms))


def test_plugin_distances_need_only_a_pair_function(rng):
    primitives = random_primitives(rng, 30)
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 400))
    compiled, python = CompiledPlugin(), PythonPlugin()
    np.testing.assert_allclose(compiled.one_to_all(spans, 3), python.one_to_all(spans, 3))
    np.testing.assert_allclose(compiled.matrix(spans), python.matrix(spans), rtol=1e-6)


def test_distances_are_registered_and_built_from_config():
    assert {"diff", "dtw"} <= set(registry.registry("distance").names())
    assert isinstance(registry.build("distance", {"name": "diff"}), Diff)
    built = registry.build("distance", {"name": "dtw", "window_ticks": 4})
    assert isinstance(built, DTW) and built.window_ticks == 4


@pytest.mark.parametrize(
    "distance", [Diff(), DTW(), DTW(window_ticks=2)], ids=["diff", "dtw", "dtw-w2"]
)
def test_early_abandoning_update_equals_the_plain_minimum(distance, rng):
    primitives = random_primitives(rng, 120, n_races=2, max_ticks=25)
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 700))
    nearest = distance.one_to_all(spans, 0)
    for i in rng.integers(0, len(spans), 6):
        expected = np.minimum(nearest, distance.one_to_all(spans, int(i)))
        distance.update_nearest(spans, int(i), nearest)
        np.testing.assert_array_equal(nearest, expected)
