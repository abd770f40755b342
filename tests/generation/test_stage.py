"""generate_library: the stage in one call, movement scaling for the distance only."""

from __future__ import annotations

import re

import numpy as np
import pytest

from macrolab.errors import ConfigError
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.distances import Diff, Spans
from macrolab.generation.selectors import maximin_select
from macrolab.generation.stage import generate_library, movement_divisors, scaled
from macrolab.generation.synthetic import synthetic_driving_primitives

DIFF = {"name": "diff"}
MAXIMIN = {"name": "maximin", "progress": False}


@pytest.fixture(scope="module")
def primitives():
    return synthetic_driving_primitives(n_races=2, seed=3)


def test_stage_equals_the_parts(primitives):
    result = generate_library(
        primitives, k=10, eps_duration_ms=1500, distance=DIFF, selector=MAXIMIN
    )
    candidates = generate_candidates(primitives, 1500)
    expected = maximin_select(Spans.from_candidates(primitives, candidates), Diff(), 10)
    assert result.indices.tolist() == expected.tolist()
    assert result.library.metadata["n_candidates"] == len(candidates)
    assert set(result.seconds) == {"candidates", "select"}


def test_scaling_changes_the_selection_not_the_macros(primitives):
    weak_wheel = primitives.__class__(
        primitives.movement_names,
        primitives.movements * np.float32([0.1, 1, 1]),
        primitives.duration_ms,
        primitives.race,
    )
    plain = generate_library(
        weak_wheel, k=12, eps_duration_ms=1500, distance=DIFF, selector=MAXIMIN
    )
    ranged = generate_library(
        weak_wheel, k=12, eps_duration_ms=1500, distance=DIFF, selector=MAXIMIN,
        movement_scale="demonstrated_range",
    )  # fmt: skip
    divisors = movement_divisors(weak_wheel, "demonstrated_range")
    np.testing.assert_allclose(divisors, np.abs(weak_wheel.movements).max(axis=0))
    candidates = generate_candidates(weak_wheel, 1500)
    expected = maximin_select(
        Spans.from_candidates(scaled(weak_wheel, divisors), candidates), Diff(), 12
    )
    assert ranged.indices.tolist() == expected.tolist() != plain.indices.tolist()
    for macro in ranged.library.macros:  # the demonstrated values, not the scaled ones
        p = macro.provenance
        np.testing.assert_array_equal(macro.movements, weak_wheel.movements[p["start"] : p["stop"]])


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("loud", "must be one of"),
        ({"stear": 2}, "unknown movements"),
        ({"steer": -1}, "movement_scale.steer must be a finite number > 0"),
        ({"steer": 0}, "movement_scale.steer must be a finite number > 0"),
        ({"steer": "abc"}, "movement_scale.steer must be a finite number > 0 .*, got 'abc'"),
    ],
)
def test_bad_movement_scale(primitives, how, message):
    with pytest.raises(ConfigError, match=message):
        movement_divisors(primitives, how)


@pytest.mark.parametrize(
    "answer, message",
    [
        (np.arange(9, dtype=float), "returned float64[9]; expected 10 whole"),
        (np.zeros(10, np.int64), "returned 1 distinct candidates of 10"),
        (np.arange(10) - 1, "returned index -1; candidates are numbered 0..49"),
        (np.arange(41, 51), "returned index 50; candidates are numbered 0..49"),
    ],
    ids=["floats-short", "repeats", "negative", "past-the-end"],
)
def test_a_selection_is_k_distinct_whole_indices(answer, message):
    from macrolab.errors import MacrolabError
    from macrolab.generation.stage import checked_selection

    with pytest.raises(MacrolabError, match=re.escape(f"selector 'mine' {message}")):
        checked_selection(answer, 10, 50, where="selector 'mine'")
    assert checked_selection(list(range(10)), 10, 50, where="").dtype == np.int64


def test_a_plugin_selector_is_checked_before_the_selection(primitives, scratch_registry):
    from macrolab.errors import MacrolabError

    registry = scratch_registry

    @registry.register("selector", "_test_repeats")
    class Repeats:
        def select(self, primitives, candidates, distance, k, rng):
            return np.zeros(k, np.int64)

    with pytest.raises(MacrolabError, match=re.escape(
        "selector '_test_repeats' (a plugin) fails its protocol check: ProtocolViolation: "
        "selection repeats a candidate"
    )):  # fmt: skip
        generate_library(primitives, k=10, eps_duration_ms=1500, distance=DIFF,
                         selector={"name": "_test_repeats"})  # fmt: skip
