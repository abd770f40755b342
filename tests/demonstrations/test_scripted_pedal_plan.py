"""The scripted driver's plan with his pedals' braking in bends (issue 16's hairpins).

Where the plan asks in its bends for far more braking than his pedals give there (more than
``PEDAL_GAP_MPS`` at the worst point of an approach), that approach is planned with the pedals'
braking; elsewhere, and on every track without such an approach, the plan is what it was. On
a track with such an approach (``demanding``) his pedals also count a fast curve as a bend.
"""

from __future__ import annotations

import numpy as np
import pytest

from macrolab import registry
from macrolab.demonstrations.scripted import (
    BEND_BRAKE_MAX,
    PEDAL_GAP_MPS,
    STRAIGHT_BRAKE_MAX,
    DriverProfile,
    ScriptedDriver,
    TrackPlan,
    braking_profile,
    in_bend,
    pedal_braking_plan,
)
from macrolab.tracks.torcs_xml import torcs_track_files

from .driving import drive_race


def _loop(approach_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A 1 km loop: a straight, a 300 m bend of curvature ``approach_per_m`` into an R15
    hairpin, a straight again; the curvature of the line and its +-10 m tightest."""
    curvature = np.zeros(1000)
    curvature[300:600] = approach_per_m
    curvature[600:620] = 1 / 15.0
    return curvature, curvature.copy()


def test_a_cap_of_one_everywhere_changes_nothing() -> None:
    curvature, tightest = _loop(1 / 200.0)
    plain = braking_profile(tightest, 9.4, 8.3, 1.0, True)
    ones = braking_profile(tightest, 9.4, 8.3, 1.0, True, np.ones(1000))
    np.testing.assert_array_equal(plain, ones)


def test_a_long_bend_into_a_hairpin_is_planned_with_the_pedals_braking() -> None:
    """An R200 leading into the hairpin: the plan's braking there is the friction circle's share
    of ``brake_a``, far more than his pedals' 0.15 brake; the approach is replanned, lower,
    and the hairpin's own speed is unchanged."""
    curvature, tightest = _loop(1 / 200.0)
    speed = braking_profile(tightest, 9.4, 8.3, 1.0, True)
    out, changed = pedal_braking_plan(speed, tightest, curvature, 9.4, 8.3, 1.0)
    cap = np.where(curvature > 1 / 400.0, BEND_BRAKE_MAX / STRAIGHT_BRAKE_MAX, 1.0)
    pedal = braking_profile(tightest, 9.4, 8.3, 1.0, True, cap)
    assert float(np.max(speed - pedal)) > PEDAL_GAP_MPS
    assert changed[450] and changed[250] and not changed[700]  # the approach, not the exit
    np.testing.assert_array_equal(out[changed], pedal[changed])
    np.testing.assert_array_equal(out[~changed], speed[~changed])
    assert np.all(out <= speed) and out[450] < speed[450] - 5.0
    assert out[610] == speed[610] == pytest.approx(np.sqrt(9.4 * 15.0))


def test_a_plan_within_the_gap_is_kept_to_the_bit() -> None:
    """A short bend into the hairpin asks for little in-bend braking: nothing changes."""
    curvature = np.zeros(1000)
    curvature[560:600] = 1 / 300.0
    curvature[600:620] = 1 / 60.0
    speed = braking_profile(curvature, 9.4, 8.3, 1.0, True)
    out, changed = pedal_braking_plan(speed, curvature, curvature, 9.4, 8.3, 1.0)
    assert not changed.any()
    np.testing.assert_array_equal(out, speed)


def _plan(name: str) -> TrackPlan:
    env = registry.build(
        "simulator", {"name": "track_driving", "track": name, "laps": 1, "end_m": None}
    )
    plan = TrackPlan(env.unwrapped.track, DriverProfile().resolved(), env.unwrapped.car.mu)
    env.close()
    return plan


@pytest.mark.parametrize("name", ["e_track_5", "g-track-2", "corkscrew", "alpine-2", "g-track-1"])
def test_the_default_list_of_experiment_tracks_is_not_demanding(name) -> None:
    """None of experiment=tracks' tracks has such an approach: they plan and drive as before
    (tests/tracks/default_list_hashes.py checks their demonstrations to the bit)."""
    if name != "e_track_5" and name not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    plan = _plan(name)
    assert not plan.demanding and not plan.pedal_planned.any()


def _race(name: str, race: int) -> tuple[ScriptedDriver, dict]:
    """Race ``race`` of the default demonstration (demo seed 0), 1 lap, its first attempt."""
    if name not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    env = registry.build(
        "simulator", {"name": "track_driving", "track": name, "laps": 1, "end_m": None}
    )
    driver, info = drive_race(env, race, DriverProfile())
    env.close()
    return driver, info


def test_e_track_1s_hairpin_is_taken() -> None:
    """docs/tracks.md's race (demo seed 0, race 0, 1 lap): he used to reach the hairpin 2628 m
    in at 25 m/s (11 planned) after braking 0.1 through the curving approach, and run wide."""
    driver, info = _race("e-track-1", 0)
    assert driver.plan.demanding
    assert info["finished"] and not info["off_track"]


def test_wheel_2s_fast_bend_is_entered_off_the_brake() -> None:
    """wheel-2, race 0: he braked 0.5 at 43 m/s on the straight and held it into the R300
    (0.46 of the grip sideways), the rear stepped out and he left the track at 4974 m; on a
    demanding track he comes off a held brake to a bend's braking as he turns in."""
    driver, info = _race("wheel-2", 0)
    assert driver.plan.demanding
    assert info["finished"] and not info["off_track"]


def test_a_fast_curve_is_a_bend_for_the_pedals_only_on_a_demanding_track() -> None:
    r500 = 1 / 500.0
    assert not in_bend(r500, 30.0, 1.2) and in_bend(r500, 45.0, 1.2)  # 0.34 of the grip
    assert not in_bend(r500, 45.0, 1.2, False) and in_bend(1 / 300.0, 10.0, 1.2, False)
