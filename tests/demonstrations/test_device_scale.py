"""The paper's device scale, converted in one place (macrolab.units)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from macrolab.demonstrations.keyboard import ControlFeel, ControlState
from macrolab.units import (
    DEVICE_QUANTUM,
    device_to_normalised,
    device_to_normalised_array,
    normalised_to_device,
    normalised_to_device_array,
)

movement = st.tuples(st.floats(-1, 1), st.floats(0, 1), st.floats(0, 1))


@given(st.lists(movement, min_size=1, max_size=20))
def test_round_trip_and_vectorised_forms_agree(rows):
    values = np.array(rows)
    device = normalised_to_device_array(values)
    np.testing.assert_allclose(device_to_normalised_array(device), values, atol=1e-12)
    for row, dev in zip(values, device, strict=True):
        np.testing.assert_allclose(normalised_to_device(*row), dev, atol=1e-12)
        np.testing.assert_allclose(device_to_normalised(*dev), row, atol=1e-12)
    assert np.all((device[:, 0] >= 40) & (device[:, 0] <= 60))
    assert np.all((device[:, 1:] >= 50) & (device[:, 1:] <= 100))


def test_the_papers_table_1_values():
    # Table 1: w 40 / 50 / 60, c 80, b 40 (released)
    assert device_to_normalised(40, 80, 40) == (-1.0, 0.6, 0.0)
    assert device_to_normalised(60, 40, 80) == (1.0, 0.0, 0.6)
    assert device_to_normalised(50, 50, 50) == (0.0, 0.0, 0.0)
    assert DEVICE_QUANTUM == {"steer": 0.1, "accel": 0.02, "brake": 0.02}


def test_gamepad_stick_and_triggers_map_onto_the_controls():
    feel = ControlFeel()
    state = ControlState()
    steer, accel, brake = state.update(
        feel,
        left=False,
        right=False,
        up=False,
        down=False,
        stick=1.0,
        accel_trigger=0.7,
        brake_trigger=0.0,
    )
    assert steer == 1.0 and accel == 0.7 and brake == 0.0
    steer, _, _ = state.update(feel, left=False, right=False, up=False, down=False, stick=0.05)
    assert abs(steer) < 1.0  # inside the dead zone the stick lets go: the wheel eases back
    half, _, _ = ControlState().update(
        feel, left=False, right=False, up=False, down=False, stick=-0.5
    )
    assert -0.5 < half < 0.0  # expo: finer near the centre
