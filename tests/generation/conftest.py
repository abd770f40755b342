"""Small real inputs for the generation tests."""

from __future__ import annotations

import numpy as np
import pytest

from macrolab.primitives import Primitives


def random_primitives(
    rng: np.random.Generator, n: int, n_races: int = 1, max_ticks: int = 40
) -> Primitives:
    """Random driving primitives in range, durations in whole ticks, races contiguous."""
    movements = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)])
    duration = rng.integers(1, max_ticks + 1, n) * 20
    race = np.sort(rng.integers(0, n_races, n))
    return Primitives.from_arrays(movements, duration, race)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
