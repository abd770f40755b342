"""The Macro-Action Generator (Eq. 2) against a literal enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from macrolab.generation.candidates import generate_candidates
from macrolab.generation.synthetic import synthetic_driving_primitives
from macrolab.primitives import Primitives

from .conftest import random_primitives


def enumerate_spans(primitives: Primitives, eps: float) -> list[tuple[int, int]]:
    """Eq. 2 literally: every u <= v in one race with total duration <= eps, race/u/v order."""
    spans = []
    n = len(primitives)
    for u in range(n):
        for v in range(u, n):
            if primitives.race[v] != primitives.race[u]:
                break
            if primitives.duration_ms[u : v + 1].sum() > eps:
                break
            spans.append((u, v + 1))
    return spans


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("eps", [0, 20, 150, 700, 1500, 10_000])
def test_matches_literal_enumeration(seed, eps):
    rng = np.random.default_rng(seed)
    primitives = random_primitives(rng, int(rng.integers(1, 60)), n_races=int(rng.integers(1, 5)))
    candidates = generate_candidates(primitives, eps)
    got = list(zip(candidates.start.tolist(), candidates.stop.tolist(), strict=True))
    assert got == enumerate_spans(primitives, eps)
    assert candidates.start.dtype == np.int64 and candidates.stop.dtype == np.int64


def test_never_crosses_races_and_includes_singles():
    primitives = Primitives.from_arrays(np.zeros((4, 3)), [100, 100, 100, 5000], [0, 0, 1, 1])
    c = generate_candidates(primitives, 1500)
    spans = list(zip(c.start.tolist(), c.stop.tolist(), strict=True))
    # (1, 3) would cross from race 0 into race 1; row 3 alone is longer than eps.
    assert spans == [(0, 1), (0, 2), (1, 2), (2, 3)]
    np.testing.assert_array_equal(c.duration_ms(primitives), [100, 200, 100, 100])


def test_exact_at_the_limit():
    primitives = Primitives.from_arrays(np.zeros((3, 3)), [500, 500, 500])
    assert len(generate_candidates(primitives, 1500)) == 6
    assert len(generate_candidates(primitives, 1499.9)) == 5


def test_paper_scale_count_on_synthetic_driving():
    primitives = synthetic_driving_primitives(n_races=1, seed=2)
    candidates = generate_candidates(primitives, 1500)
    assert 500 <= len(primitives) <= 700
    assert 1_500 <= len(candidates) <= 2_600  # the paper: 2,034 from one race


def test_the_bundled_example_is_one_paper_scale_race():
    from macrolab.apps.generate import example_csv
    from macrolab.generation.primitive_csv import read_primitive_csv

    primitives = read_primitive_csv(example_csv())
    assert primitives.n_races == 1
    assert 1_500 <= len(generate_candidates(primitives, 1500)) <= 4_000
