"""The scripted driver's braking from high speed (issue 16's street-1 and spring).

Braking hard above about 40 m/s makes the built-in car's rear step out even in a straight
line; on an approach where the speed the car reaches falls far (``FAST_DROP_MPS``), or on a
demanding track from above ``FAST_BRAKING_MPS``, the driver plans lighter braking (so he starts
earlier), brakes at most ``FAST_BRAKE_MAX`` while fast and eases off instead of letting go when
the rear steps out. On every other track, the plan and the driving are what they were.
"""

from __future__ import annotations

import numpy as np
import pytest

from macrolab import registry
from macrolab.demonstrations.demonstrators import race_seed
from macrolab.demonstrations.scripted import (
    DEMANDING_PEDAL_GAP_MPS,
    FAST_BRAKE_MAX,
    FAST_BRAKING_MPS,
    FAST_DROP_MPS,
    DriverProfile,
    ScriptedDriver,
    TrackPlan,
    braking_profile,
    fast_braking_plan,
    fast_braking_zones,
    pedal_braking_plan,
    reachable_speed,
)
from macrolab.simulators.track_driving.car import CarParameters, top_speed_mps
from macrolab.tracks.torcs_xml import torcs_track_files

#: a stadium 14 m wide: two 900 m straights, each into a 180-degree R16 hairpin
STADIUM = """width_m: 14
segments:
  - {name: s1, type: str, length_m: 900}
  - {name: h1, type: lft, radius_m: 16, arc_deg: 180}
  - {name: s2, type: str, length_m: 900}
  - {name: h2, type: lft, radius_m: 16, arc_deg: 180}
"""
#: where the stadium's hairpins begin (its lap is 1900.5 m)
HAIRPINS_M = (900.0, 1800.0 + 16 * np.pi)


def _hairpin_loop() -> np.ndarray:
    """The +-10 m tightest curvature of a 2 km loop: a 1 km straight into an R16."""
    curvature = np.zeros(2000)
    curvature[1000:1050] = 1 / 16.0
    return curvature


def test_reachable_speed_stays_below_the_cars_top_speed() -> None:
    """A plan of 90 m/s on the straight is not where the car is: full throttle from the
    hairpin reaches less, rising all the way, and never the top speed in 1 km."""
    car = CarParameters()
    speed = braking_profile(_hairpin_loop(), 9.4, 8.3, 1.0, False)
    reach = reachable_speed(speed, 1.0, car)
    assert np.all(reach <= speed)
    assert np.all(np.diff(reach[1050:1900]) >= 0)
    assert 45.0 < reach[1990] < top_speed_mps(car)


def test_a_big_drop_is_a_fast_braking_zone_and_a_small_one_is_not() -> None:
    """A zone is where the reachable speed falls; it counts when it falls over FAST_DROP_MPS,
    or (demanding) when it starts above FAST_BRAKING_MPS."""
    reach = np.full(100, 20.0)
    reach[10:20] = np.linspace(20.0 + FAST_DROP_MPS + 2.0, 20.0, 10)  # falls 38 m/s
    reach[50:60] = np.linspace(FAST_BRAKING_MPS + 5.0, 20.0, 10)  # falls 25, from 45
    zones = fast_braking_zones(reach)
    assert zones[10:19].all() and not zones[50:60].any() and zones.sum() == 9
    demanding = fast_braking_zones(reach, demanding=True)
    assert demanding[10:19].all() and demanding[50:59].all()
    assert not fast_braking_zones(np.full(100, 60.0)).any()


def test_without_a_zone_the_plan_is_kept_to_the_bit() -> None:
    speed = braking_profile(_hairpin_loop(), 9.4, 8.3, 1.0, False)
    lighter = np.minimum(speed, speed - 1.0)
    out, where = fast_braking_plan(speed, np.zeros(2000, bool), lighter)
    np.testing.assert_array_equal(out, speed)
    assert not where.any()


def test_lighter_braking_above_the_speed_starts_earlier_and_keeps_the_hairpins_speed() -> None:
    """Braking at half his usual above 40 m/s (0.7 below) he slows earlier on the straight,
    reaches the hairpin at its speed all the same; ``fast=None`` is the plan as before."""
    tightest = _hairpin_loop()
    usual = braking_profile(tightest, 9.4, 8.3, 1.0, False)
    np.testing.assert_array_equal(usual, braking_profile(tightest, 9.4, 8.3, 1.0, False, None))
    lighter = braking_profile(tightest, 9.4, 8.3, 1.0, False, fast=(40.0, 0.5, 0.7))
    assert np.all(lighter <= usual)
    assert lighter[1020] == usual[1020] == pytest.approx(np.sqrt(9.4 * 16.0))
    # 40 m/s comes 1.6 times further before the hairpin (1/0.7 of the distance from its speed)
    first_40 = int(np.argmax(usual[:1000] < 40.0))
    assert int(np.argmax(lighter[:1000] < 40.0)) < first_40 - 30
    zones = np.zeros(2000, bool)
    zones[900:1000] = True
    out, where = fast_braking_plan(usual, zones, lighter)
    np.testing.assert_array_equal(
        out[where & (lighter < usual)], lighter[where & (lighter < usual)]
    )
    assert where[900:1000].all() and not where[1100:1800].any()


@pytest.mark.parametrize("name", ["e_track_5", "g-track-2", "corkscrew", "alpine-2", "g-track-1"])
def test_the_default_list_has_no_fast_braking_zone(name) -> None:
    """experiment=tracks' tracks plan and drive as before: no point braked the new way
    (tests/tracks/default_list_hashes.py checks their demonstrations to the bit)."""
    if name != "e_track_5" and name not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    env = registry.build(
        "simulator", {"name": "track_driving", "track": name, "laps": 1, "end_m": None}
    )
    base = env.unwrapped
    plan = TrackPlan(base.track, DriverProfile().resolved(), base.car.mu, car=base.car)
    without = TrackPlan(base.track, DriverProfile().resolved(), base.car.mu)
    env.close()
    assert not plan.fast_braking.any()
    np.testing.assert_array_equal(plan.speed, without.speed)


def _drive_stadium(env, without_fast_braking: bool = False) -> tuple[dict, list, list]:
    """Race 1 of demo seed 0 on the stadium (2 laps): the last info, the brake held above
    42 m/s, the speeds at the hairpins' entries; ``without_fast_braking``: planned without
    the car, as before (no fast braking zone, so no new rule runs)."""
    seed = race_seed(0, 1, 0)
    driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(seed))
    if without_fast_braking:
        driver.plan = TrackPlan(driver.plan.track, driver.profile, driver.mu)
    _, info = env.reset(seed=seed % (2**31))
    driver.reset(info)
    fast_brakes, entries, last = [], [], 0.0
    for _ in range(20_000):
        _, _, terminated, truncated, info = env.step(driver.act())
        driver.observe(info)
        here = info["progress_m"] % driver.plan.length_m
        if info["speed_mps"] > FAST_BRAKING_MPS + 2.0 and driver.brake > 0:
            fast_brakes.append(driver.brake)
        entries += [info["speed_mps"] for h in HAIRPINS_M if last < h <= here]
        last = here
        if terminated or truncated:
            break
    return info, fast_brakes, entries


def test_a_straight_into_a_hairpin_is_braked_to_the_plan_and_stays_on(tmp_path) -> None:
    """The stadium's 900 m straights reach about 60 m/s into an R16: a fast braking zone. He
    brakes at most 0.2 above 40 m/s there, reaches each hairpin near its planned speed and
    drives two laps on the track; planned and driven as before he leaves it (923 m in)."""
    path = tmp_path / "stadium.yaml"
    path.write_text(STADIUM)
    env = registry.build(
        "simulator", {"name": "track_driving", "track": str(path), "laps": 2, "end_m": None}
    )
    plan = ScriptedDriver(env, DriverProfile(), np.random.default_rng(0)).plan
    usual = TrackPlan(plan.track, DriverProfile().resolved(), env.unwrapped.car.mu)
    assert plan.fast_braking[plan.index(800.0)] and plan.fast_braking[plan.index(1750.0)]
    assert plan.target_speed(800.0) < usual.target_speed(800.0) - 5.0
    info, fast_brakes, entries = _drive_stadium(env)
    before, _, _ = _drive_stadium(env, without_fast_braking=True)
    env.close()
    assert info["finished"] and not info["off_track"]
    assert fast_brakes and max(fast_brakes) <= FAST_BRAKE_MAX == 0.2
    assert len(entries) == 4
    assert max(entries) < plan.target_speed(HAIRPINS_M[0]) + 4.0
    assert before["off_track"] and before["progress_m"] < 1000.0


def test_on_a_demanding_track_an_approach_is_replanned_from_a_smaller_gap() -> None:
    """A short R300 into an R60: the pedals' plan is lower by less than PEDAL_GAP_MPS (kept
    on any track) but by more than DEMANDING_PEDAL_GAP_MPS (taken on a demanding one)."""
    curvature = np.zeros(1000)
    curvature[560:600] = 1 / 300.0
    curvature[600:620] = 1 / 60.0
    speed = braking_profile(curvature, 9.4, 8.3, 1.0, True)
    _, kept = pedal_braking_plan(speed, curvature, curvature, 9.4, 8.3, 1.0)
    out, changed = pedal_braking_plan(
        speed, curvature, curvature, 9.4, 8.3, 1.0, gap=DEMANDING_PEDAL_GAP_MPS
    )
    assert not kept.any() and changed[580]
    assert np.all(out <= speed) and out[580] < speed[580] - DEMANDING_PEDAL_GAP_MPS
