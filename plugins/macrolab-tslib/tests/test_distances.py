"""tslib_dtw: the protocol, agreement with macrolab's own DTW, and dtaidistance's extras."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.generation.distances import Spans
from macrolab.protocols import check_distance

from macrolab_tslib.distances import TslibDTW, tick_series


def macro(draw: st.DrawFn, max_primitives: int = 4) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(1, max_primitives))
    values = st.floats(0, 1, allow_nan=False, width=32)
    movements = np.array(draw(st.lists(st.tuples(values, values, values), min_size=n, max_size=n)))
    ticks = np.array(draw(st.lists(st.integers(1, 6), min_size=n, max_size=n)))
    return movements.astype(np.float32), (ticks * 20).astype(np.int64)


@st.composite
def macro_pairs(draw: st.DrawFn) -> tuple:
    return (*macro(draw), *macro(draw))


def test_registered_with_its_provider() -> None:
    component = registry.get("distance", "tslib_dtw")
    assert component.factory is TslibDTW
    assert component.provider == "macrolab-tslib"
    assert component.entry_point == "tslib = macrolab_tslib.components"


def test_follows_the_distance_protocol(primitives, candidates) -> None:
    check_distance(TslibDTW(), primitives, candidates)
    check_distance(TslibDTW(window_ticks=3, psi_ticks=2, penalty=0.1), primitives, candidates)


@settings(max_examples=150, deadline=None)
@given(macro_pairs())
def test_unconstrained_equals_macrolab_dtw(pair: tuple) -> None:
    builtin = registry.build("distance", {"name": "dtw"})
    ours = TslibDTW()
    assert ours.pair(*pair) == pytest.approx(builtin.pair(*pair), rel=1e-9, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(macro_pairs(), st.integers(0, 4))
def test_window_matches_builtin_on_equal_lengths(pair: tuple, window: int) -> None:
    a_m, a_d, b_m, b_d = pair
    # Same number of ticks: b's durations are a's, rotated.
    b_m = np.resize(b_m, a_m.shape).astype(np.float32)
    b_d = np.roll(a_d, 1)
    builtin = registry.build("distance", {"name": "dtw", "window_ticks": window})
    ours = TslibDTW(window_ticks=window)
    assert ours.pair(a_m, a_d, b_m, b_d) == pytest.approx(
        builtin.pair(a_m, a_d, b_m, b_d), rel=1e-9, abs=1e-9
    )


@settings(max_examples=100, deadline=None)
@given(macro_pairs())
def test_relaxations_move_the_distance_the_right_way(pair: tuple) -> None:
    plain = TslibDTW().pair(*pair)
    assert TslibDTW(psi_ticks=2).pair(*pair) <= plain + 1e-9
    assert TslibDTW(penalty=0.5).pair(*pair) >= plain - 1e-9
    assert TslibDTW(window_ticks=1).pair(*pair) >= plain - 1e-9


def test_psi_forgives_a_shifted_start() -> None:
    ramp = np.linspace(0, 1, 10, dtype=np.float32)[:, None].repeat(3, axis=1)
    durations = np.full(10, 20, np.int64)
    late = np.vstack([np.zeros((2, 3), np.float32), ramp[:-2]])
    assert TslibDTW().pair(ramp, durations, late, durations) > 0
    assert TslibDTW(psi_ticks=2).pair(ramp, durations, late, durations) == pytest.approx(0.0)


def test_rows_and_matrix_agree_with_pairs(primitives, candidates) -> None:
    spans = Spans.from_candidates(primitives, candidates.subset(np.arange(60)))
    distance = TslibDTW(window_ticks=4)
    matrix = distance.matrix(spans, dtype=np.float64)
    for i in (0, 17, 59):
        row = np.full(len(spans), -1.0)
        distance.fill_row(spans, i, 10, row)
        assert np.all(row[:10] == -1.0)  # left alone below `first`
        expected = [distance.pair(*spans.span(i), *spans.span(j)) for j in range(len(spans))]
        np.testing.assert_allclose(row[10:], expected[10:], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(matrix[i], expected, rtol=1e-12, atol=1e-12)


def test_tick_series_uses_the_executor_rounding() -> None:
    series = tick_series(np.array([[1, 0, 0], [0, 1, 0]], np.float32), np.array([30, 10]))
    # 30 ms -> 2 ticks (rounded to nearest, half to even gives 2), 10 ms -> at least 1 tick.
    assert series.shape == (3, 3)


@pytest.mark.parametrize(
    ("params", "key"),
    [
        ({"window_ticks": -1}, "window_ticks"),
        ({"psi_ticks": 1.5}, "psi_ticks"),
        ({"penalty": -1}, "penalty"),
    ],
)
def test_bad_parameters_fail_with_one_line(params: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=f"distance.{key} must be"):
        registry.build("distance", {"name": "tslib_dtw", **params})


def test_matrix_in_blocks_with_progress(primitives, candidates, monkeypatch) -> None:
    import macrolab_tslib.distances as module

    spans = Spans.from_candidates(primitives, candidates.subset(np.arange(50)))
    distance = TslibDTW(psi_ticks=1)
    whole = distance.matrix(spans, dtype=np.float64)
    monkeypatch.setattr(module, "MATRIX_BLOCK_ROWS", 7)  # 8 blocks, the last one short
    blocked = distance.matrix(spans, dtype=np.float32, progress=True)
    assert blocked.dtype == np.float32
    np.testing.assert_allclose(blocked, whole, rtol=1e-6)
    np.testing.assert_allclose(whole, whole.T)
    assert np.all(np.diag(whole) == 0)
