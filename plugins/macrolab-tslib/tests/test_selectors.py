"""medoid_kcenter: the protocol, its seed rule, farthest-first, and the k-center bound."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.distances import Spans
from macrolab.primitives import Primitives
from macrolab.protocols import check_selector

from macrolab_tslib.selectors import MedoidKCenter


def diff():
    return registry.build("distance", {"name": "diff"})


def test_follows_the_selector_protocol(primitives, candidates) -> None:
    selection = check_selector(
        MedoidKCenter(sample_size=16, progress=True), primitives, candidates, diff(), 12
    )
    assert len(selection) == 12
    check_selector(
        MedoidKCenter(),
        primitives,
        candidates,
        registry.build("distance", {"name": "tslib_dtw"}),
        6,
    )


def test_exact_medoid_then_farthest_first(primitives, candidates) -> None:
    subset = candidates.subset(np.arange(150))
    matrix = diff().matrix(Spans.from_candidates(primitives, subset), dtype=np.float64)
    selector = MedoidKCenter(sample_size=1000)  # >= N: every candidate, the exact medoid
    chosen = selector.select(primitives, subset, diff(), 10, np.random.default_rng(0))
    assert chosen[0] == int(np.argmin(matrix.sum(axis=1)))
    for step in range(1, len(chosen)):
        nearest = matrix[:, chosen[:step]].min(axis=1)
        nearest[chosen[:step]] = -1.0
        assert chosen[step] == int(np.argmax(nearest))  # farthest, lowest index on ties


def test_same_seed_same_selection_other_seed_other_sample(primitives, candidates) -> None:
    selector = MedoidKCenter(sample_size=8)
    runs = [
        selector.select(primitives, candidates, diff(), 8, np.random.default_rng(seed))
        for seed in (1, 1, 2, 3, 4)
    ]
    assert np.array_equal(runs[0], runs[1])
    assert len({tuple(run) for run in runs[1:]}) > 1


@st.composite
def small_primitive_sets(draw: st.DrawFn) -> Primitives:
    n = draw(st.integers(3, 9))
    steer = draw(st.lists(st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0]), min_size=n, max_size=n))
    ticks = draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))
    movements = np.column_stack([steer, np.full(n, 0.5), np.zeros(n)])
    return Primitives.from_arrays(movements, np.array(ticks) * 20)


@settings(max_examples=40, deadline=None)
@given(small_primitive_sets(), st.integers(1, 4))
def test_two_approximation_of_the_k_center_radius(primitives: Primitives, k: int) -> None:
    candidates = generate_candidates(primitives, 120)
    if len(candidates) < k:
        return
    matrix = diff().matrix(Spans.from_candidates(primitives, candidates), dtype=np.float64)
    chosen = MedoidKCenter(sample_size=4).select(
        primitives, candidates, diff(), k, np.random.default_rng(0)
    )
    radius = matrix[:, chosen].min(axis=1).max()
    best = min(
        matrix[:, list(centres)].min(axis=1).max()
        for centres in itertools.combinations(range(len(candidates)), k)
    )
    assert radius <= 2 * best + 1e-9


def test_bad_sample_size_fails_with_one_line() -> None:
    with pytest.raises(ConfigError, match="selector.sample_size must be a whole number >= 1"):
        registry.build("selector", {"name": "medoid_kcenter", "sample_size": 0})
