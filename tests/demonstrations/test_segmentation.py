"""Segmentation of tick logs into primitive actions (Eq. 1): properties and options."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab.demonstrations.segmentation import (
    SegmentationOptions,
    quantise,
    segment_races,
    segment_ticks,
)
from macrolab.errors import ConfigError
from macrolab.units import DEVICE_QUANTUM, expand_to_ticks

EXACT = SegmentationOptions.from_config(
    {"quantisation": "none", "tolerance": 0.0, "min_duration_ms": 0}
)


@st.composite
def held_ticks(draw, max_holds: int = 40):
    """Tick logs made of holds on the device grid (what a person on the paper's device does)."""
    n = draw(st.integers(1, max_holds))
    steer = draw(st.lists(st.integers(-10, 10), min_size=n, max_size=n))
    accel = draw(st.lists(st.integers(0, 50), min_size=n, max_size=n))
    brake = draw(st.lists(st.integers(0, 50), min_size=n, max_size=n))
    lengths = draw(st.lists(st.integers(1, 40), min_size=n, max_size=n))
    holds = np.column_stack([np.array(steer) / 10, np.array(accel) / 50, np.array(brake) / 50])
    return np.repeat(holds, lengths, axis=0)


@settings(max_examples=60, deadline=None)
@given(held_ticks())
def test_exact_segmentation_round_trips(ticks):
    values, durations = segment_ticks(ticks, EXACT)
    assert durations.sum() == 20 * len(ticks)
    np.testing.assert_allclose(expand_to_ticks(values, durations), ticks, atol=1e-6)
    # maximal holds: neighbours always differ
    assert np.all(np.any(np.abs(np.diff(values, axis=0)) > 0, axis=1))


@settings(max_examples=60, deadline=None)
@given(held_ticks(), st.floats(0.0, 0.5))
def test_every_tick_stays_within_tolerance_of_its_primitive(ticks, tolerance):
    options = SegmentationOptions.from_config(
        {"quantisation": "none", "tolerance": tolerance, "min_duration_ms": 0}
    )
    values, durations = segment_ticks(ticks, options)
    expanded = expand_to_ticks(values, durations)
    assert len(expanded) == len(ticks)
    assert np.all(np.abs(expanded - ticks) <= tolerance + 1e-6)


@settings(max_examples=60, deadline=None)
@given(held_ticks(), st.sampled_from([40, 100, 200]))
def test_min_duration_keeps_total_and_bounds_every_primitive(ticks, min_ms):
    options = SegmentationOptions.from_config({"quantisation": "device", "min_duration_ms": min_ms})
    values, durations = segment_ticks(ticks, options)
    assert durations.sum() == 20 * len(ticks)
    if len(ticks) * 20 >= min_ms:
        assert durations.min() >= min_ms
    else:
        assert len(durations) == 1


@settings(max_examples=40, deadline=None)
@given(held_ticks(), st.sampled_from([100, 500, 1500]))
def test_max_duration_splits_long_holds(ticks, max_ms):
    options = SegmentationOptions.from_config({"min_duration_ms": 0, "max_duration_ms": max_ms})
    values, durations = segment_ticks(ticks, options)
    assert durations.max() <= max_ms
    assert durations.sum() == 20 * len(ticks)
    np.testing.assert_allclose(
        expand_to_ticks(values, durations), quantise(ticks, options), atol=1e-6
    )


def test_device_quantisation_removes_jitter_of_an_analogue_device():
    rng = np.random.default_rng(3)
    holds = np.array([[0.3, 0.6, 0.0], [-0.2, 0.0, 0.5], [0.0, 1.0, 0.0]])
    ticks = np.repeat(holds, [25, 10, 40], axis=0)
    noisy = ticks + rng.normal(0, 0.002, ticks.shape)
    noisy[:, 1:] = np.abs(noisy[:, 1:])
    device = SegmentationOptions.from_config({"quantisation": "device"})
    assert device.quantisation == (
        DEVICE_QUANTUM["steer"],
        DEVICE_QUANTUM["accel"],
        DEVICE_QUANTUM["brake"],
    )
    values, durations = segment_ticks(noisy, device)
    np.testing.assert_allclose(values, holds, atol=1e-6)
    assert durations.tolist() == [500, 200, 800]
    # the default grid (wheel 0.01, pedals 0.02) with the default 60 ms minimum does the same
    values, durations = segment_ticks(noisy, SegmentationOptions())
    np.testing.assert_allclose(values, holds, atol=1e-6)
    assert durations.tolist() == [500, 200, 800]


def test_short_blip_is_absorbed_into_the_closer_neighbour_and_neighbours_merge():
    ticks = np.repeat(
        np.array([[0.1, 1, 0], [0.2, 1, 0], [0.1, 1, 0], [-0.5, 0, 1]]), [10, 1, 10, 10], axis=0
    )
    options = SegmentationOptions.from_config({"min_duration_ms": 60})
    values, durations = segment_ticks(ticks, options)
    np.testing.assert_allclose(values, [[0.1, 1, 0], [-0.5, 0, 1]], atol=1e-6)
    assert durations.tolist() == [420, 200]


def test_races_get_ids_in_order_and_never_merge_across_races():
    a = np.repeat([[0.0, 1.0, 0.0]], 30, axis=0)
    primitives = segment_races([a, a, a], SegmentationOptions())
    assert primitives.race.tolist() == [0, 1, 2]
    assert primitives.duration_ms.tolist() == [600, 600, 600]


@pytest.mark.parametrize(
    ("cfg", "key"),
    [
        ({"tolerence": 0.1}, "tolerence"),
        ({"tolerance": -0.1}, "segmentation.tolerance.steer"),
        ({"quantisation": "coarse"}, "segmentation.quantisation"),
        ({"min_duration_ms": -20}, "segmentation.min_duration_ms"),
        ({"max_duration_ms": 0}, "segmentation.max_duration_ms"),
        ({"tolerance": {"wheel": 0.1}}, "wheel"),
    ],
)
def test_bad_options_name_the_key(cfg, key):
    with pytest.raises(ConfigError, match=key):
        SegmentationOptions.from_config(cfg)
