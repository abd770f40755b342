"""Fixtures from macrolab itself: real primitives, real candidates, a real simulator."""

from __future__ import annotations

import os

import numpy as np
import pytest
from macrolab.generation.candidates import Candidates, generate_candidates
from macrolab.generation.synthetic import synthetic_driving_primitives
from macrolab.primitives import Primitives

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def primitives() -> Primitives:
    """Two scripted human-like races (macrolab's own synthetic driver), trimmed for speed."""
    full = synthetic_driving_primitives(n_races=2, seed=3)
    keep = np.concatenate([np.flatnonzero(full.race == r)[:80] for r in (0, 1)])
    return Primitives(
        full.movement_names, full.movements[keep], full.duration_ms[keep], full.race[keep]
    )


@pytest.fixture(scope="session")
def candidates(primitives: Primitives) -> Candidates:
    """Every span of at most 600 ms (the Macro-Action Generator, Eq. 2)."""
    return generate_candidates(primitives, 600)
