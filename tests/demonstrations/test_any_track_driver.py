"""The scripted driver on any track: its limit, its shipped defaults, its discarded attempts."""

from __future__ import annotations

import gzip
import json
from dataclasses import fields
from importlib import resources

import numpy as np
import pytest
import yaml

from macrolab import registry
from macrolab.demonstrations.collect import collect_demonstrations
from macrolab.demonstrations.demonstrators import ScriptedDemonstrator
from macrolab.demonstrations.scripted import (
    DriverProfile,
    ScriptedDriver,
    TrackPlan,
    braking_profile,
    narrow_track_caution,
)
from macrolab.demonstrations.statistics import attempt_metrics, demo_statistics
from macrolab.tracks import load_track
from macrolab.units import GRAVITY_MPS2

from .driving import drive_race

S_BEND = """width_m: 10
orientation: clockwise
segments:
  - {name: s1, type: str, length_m: 150}
  - {name: r1, type: rgt, radius_m: 30, arc_deg: 90}
  - {name: l1, type: lft, radius_m: 30, arc_deg: 90}
  - {name: s2, type: str, length_m: 120}
  - {name: r2, type: rgt, radius_m: 60, arc_deg: 180}
  - {name: s3, type: str, length_m: 330}
  - {name: r3, type: rgt, radius_m: 90, arc_deg: 180}
"""


def test_the_signature_is_the_one_source_of_the_defaults() -> None:
    """conf/demonstrator/scripted.yaml names only its schema: its values are the signature's,
    whose driver defaults are DriverProfile's."""
    yaml_file = resources.files("macrolab.conf") / "demonstrator" / "scripted.yaml"
    assert set(yaml.safe_load(yaml_file.read_text())) == {"defaults"}
    shipped = registry.load_config_file(str(yaml_file))
    demonstrator = ScriptedDemonstrator()
    assert demonstrator.profile == DriverProfile()
    assert DriverProfile().steer_step == shipped["steer_step"] == 0.02
    profile_keys = {field.name for field in fields(DriverProfile)}
    for key, value in shipped.items():
        if key in profile_keys:
            assert getattr(demonstrator.profile, key) == value, key
    assert (demonstrator.races, demonstrator.laps) == (shipped["races"], shipped["laps"]) == (10, 2)
    assert registry.build("demonstrator", shipped).profile == DriverProfile()


def test_on_e_track_5_the_limit_never_binds() -> None:
    """The limit (brake hard when past it) is never reached by the default driver on E-Track 5,
    so its default demonstration is what it was before the limit existed (to the bit). Three
    races of the default demonstration's ten (seed 0) here; docs/tracks.md has all ten."""
    env = registry.build("simulator", {"name": "track_driving", "laps": 2})
    for race in (0, 5, 9):
        driver, info = drive_race(env, race, DriverProfile())
        assert info["finished"] and not info["off_track"]
        assert driver.limit_ticks == 0
    env.close()


def test_narrow_clockwise_s_bend_track_is_driven_without_discards(tmp_path) -> None:
    """The issue's case: 10 m wide, clockwise, an R30 S-bend (6 of 16 attempts used to fail)."""
    track = tmp_path / "s_bend.yaml"
    track.write_text(S_BEND)
    collected = collect_demonstrations(
        {"name": "track_driving", "track": str(track)},
        {"name": "scripted", "races": 4, "laps": 1},
        None,
        seed=0,
        out_dir=tmp_path / "demo",
        progress=False,
    )
    assert collected.demo.metadata["discarded_attempts"] == 0
    assert collected.demo.metadata["attempts"] == 4
    assert attempt_metrics(collected.demo) == {
        "demo/discarded_attempts": 0.0,
        "demo/off_track_rate": 0.0,
    }
    line = demo_statistics(collected.primitives, collected.demo).lines()[0]
    assert "discarded attempts: 0 of 4 (0 off the track)" in line


def test_a_cached_demonstration_keeps_its_discarded_attempts(tmp_path) -> None:
    """Resuming (the main job's cache) keeps the counts the demo was recorded with."""
    simulator = {"name": "track_driving", "section": None, "end_m": None}
    demonstrator = {"name": "scripted", "races": 1, "laps": 1}
    first = collect_demonstrations(
        simulator, demonstrator, None, seed=1, out_dir=tmp_path, progress=False
    )
    assert first.demo.metadata["attempts"] == 1
    # as if the recording had discarded two attempts (one off the track) before this race
    path = tmp_path / "demo.csv.gz"
    lines = gzip.decompress(path.read_bytes()).decode().split("\n")
    meta = json.loads(lines[1][1:])
    meta.update({"attempts": 3, "discarded_attempts": 2, "off_track_attempts": 1})
    lines[1] = "# " + json.dumps(meta)
    path.write_bytes(gzip.compress("\n".join(lines).encode()))
    cached = collect_demonstrations(
        simulator, demonstrator, None, seed=1, out_dir=tmp_path, progress=False
    )
    assert cached.resumed_races == 1
    assert cached.demo.metadata["discarded_attempts"] == 2
    assert attempt_metrics(cached.demo)["demo/off_track_rate"] == 1 / 3


# a long straight, a fast R150 bend straight into a tight R70 (as alpine-2's first corner)
INTO_TIGHTER = """width_m: {width}
segments:
  - {{name: s1, type: str, length_m: 320}}
  - {{name: c1, type: lft, radius_m: 150, arc_deg: 40}}
  - {{name: c2, type: lft, radius_m: 70, arc_deg: 140}}
  - {{name: s2, type: str, length_m: 371.423}}
  - {{name: c3, type: lft, radius_m: 79.358, arc_deg: 180}}
"""


def _plan(tmp_path, width: float) -> TrackPlan:
    path = tmp_path / f"into_tighter_{width:g}.yaml"
    path.write_text(INTO_TIGHTER.format(width=width))
    return TrackPlan(load_track(path), DriverProfile().resolved(), 1.2)


def test_braking_in_a_bend_shares_the_grip_on_a_narrow_track(tmp_path) -> None:
    """On a 10 m track the driver slows before the R150 that leads into the R70: in the R150 he
    cannot brake as hard as on the straight (friction circle); on a 20 m track he plans as
    E-Track 5's driver always did (no circle)."""
    narrow, roomy = _plan(tmp_path, 10.0), _plan(tmp_path, 20.0)
    c1_entry = narrow.index(320.0)
    tightest = np.abs(narrow.curvature)
    caution = narrow_track_caution(10.0, 0.8)
    corner_a = DriverProfile().resolved().corner_grip * 1.2 * GRAVITY_MPS2 * caution
    brake_a = DriverProfile().resolved().brake_grip * 1.2 * GRAVITY_MPS2 * caution
    # a narrow track's profile is the circle's: lower than straight-line braking would give
    plain = braking_profile(np.maximum(tightest, 0.0), corner_a, brake_a, narrow.step_m, False)
    assert narrow.speed[c1_entry] < plain[c1_entry] - 1.0
    assert np.all(narrow.speed <= plain + 1e-9)
    # the roomy track: the circle is off, its plan is straight-line braking
    wide_tightest = np.abs(roomy.curvature)
    assert roomy.speed[roomy.index(100.0)] > narrow.speed[c1_entry]
    assert roomy.speed.shape == narrow.speed.shape
    assert np.isfinite(wide_tightest).all()


def test_braking_profile_reaches_each_bend_at_its_speed() -> None:
    """A loop with a gentle bend into a tight one: the speed rises away from the tight one at
    the braking rate; with the circle it is lower in the gentle bend (he brakes less hard
    there) and never higher anywhere."""
    n = 400
    curvature = np.zeros(n)
    curvature[150:200] = 1 / 150.0
    curvature[200:210] = 1 / 50.0
    plain = braking_profile(curvature, 10.0, 8.0, 1.0, False)
    circle = braking_profile(curvature, 10.0, 8.0, 1.0, True)
    assert plain[205] == pytest.approx(np.sqrt(10.0 * 50.0)) == circle[205]
    assert plain[199] == pytest.approx(np.sqrt(plain[200] ** 2 + 2 * 8.0 * 1.0))
    assert np.all(circle <= plain + 1e-12)
    assert circle[180] < plain[180] - 0.5
    assert circle[150] < plain[150] - 2.0  # the bend's entry: 33.9 m/s, not 36.1


def test_hard_braking_leaves_the_grip_the_wheel_turn_uses() -> None:
    """Past the limit the driver brakes within the friction circle of his wheel's turn: hard with
    the wheel straight, as before with it a little turned at low speed, little at speed."""
    env = registry.build("simulator", {"name": "track_driving"})
    driver = ScriptedDriver(env, DriverProfile(), np.random.default_rng(0))
    straight_m = 10.0  # E-Track 5's start straight
    driver.steer = 0.0
    assert driver._hard_brake(35.0, straight_m) == pytest.approx(0.8)
    driver.steer = 0.04
    assert driver._hard_brake(10.0, straight_m) == pytest.approx(0.8 - 2 * 0.04)
    at_speed = driver._hard_brake(36.0, straight_m)
    used = (
        36.0**2 * np.tan(0.04 * driver.steer_lock) / driver.wheelbase / (driver.mu * GRAVITY_MPS2)
    )
    assert at_speed == pytest.approx(0.8 * np.sqrt(1 - used**2)) and at_speed < 0.72 - 0.05
    driver.steer = 0.12
    assert driver._hard_brake(35.0, straight_m) == 0.1  # the turn uses all the grip: the floor
    env.close()


def test_g_track_1s_race_that_spun_under_hard_braking_stays_on() -> None:
    """The race docs/tracks.md names (demo seed 0, race 2, 2 laps): he used to arrive at the R100
    kink too fast, brake 0.8 as he turned in, and spin off 1739 m into lap 2."""
    from macrolab.tracks.torcs_xml import torcs_track_files

    if "g-track-1" not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    env = registry.build(
        "simulator", {"name": "track_driving", "track": "g-track-1", "laps": 2, "end_m": None}
    )
    driver, info = drive_race(env, 2, DriverProfile())
    assert info["finished"] and not info["off_track"]
    assert driver.limit_ticks > 0  # the limit bound, so the hard braking was driven
    env.close()


def test_a_long_track_records_within_the_simulators_own_limit(tmp_path) -> None:
    """spring's lap takes the driver about 840 s, past the 600 s a race was once allowed: the
    default limit is the simulator's episode limit (30 s + 1 s per 5 m), so it records."""
    from macrolab.tracks.torcs_xml import torcs_track_files

    if "spring" not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    simulator = {"name": "track_driving", "track": "spring", "laps": 1, "end_m": None}
    env = registry.build("simulator", simulator)
    assert ScriptedDemonstrator().race_limit_s(env) == env.unwrapped.max_time_s > 4_000
    assert ScriptedDemonstrator(max_race_s=600).race_limit_s(env) == 600.0
    env.close()
    collected = collect_demonstrations(
        simulator, {"name": "scripted", "races": 1, "laps": 1}, None, seed=0,
        out_dir=tmp_path / "demo", progress=False,
    )  # fmt: skip
    assert collected.demo.metadata["discarded_attempts"] == 0
    (race,) = collected.demo.races
    assert race.lap_times_s[0] > 600
