"""The scripted driver on a very fast track (the car reaches over ``VERY_FAST_MPS`` somewhere).

There every approach from above ``FAST_BRAKING_MPS`` is a fast braking zone (as on a demanding
track), and on such a track or a demanding one, above ``FAST_BRAKING_MPS``, he corrects his
wheel once it is more than ``FAST_STEER_SLACK_STEPS`` of a step off. The default list of
``experiment=tracks`` is neither, so it plans and drives as before; the races below are the
ones that left the track at 10 races x 2 laps before (tests/tracks/driver_all_10x2.csv).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from macrolab import registry
from macrolab.demonstrations import scripted
from macrolab.demonstrations.scripted import (
    VERY_FAST_MPS,
    DriverProfile,
    TrackPlan,
    reachable_speed,
)
from macrolab.tracks.torcs_xml import torcs_track_files

from .driving import drive_race


def _env(name: str, laps: int = 2):
    if name != "e_track_5" and name not in torcs_track_files():
        pytest.skip("needs TORCS's track data (torcs-data)")
    return registry.build(
        "simulator", {"name": "track_driving", "track": name, "laps": laps, "end_m": None}
    )


@pytest.mark.parametrize(
    ("name", "very_fast"),
    [
        *((n, False) for n in ("e_track_5", "g-track-2", "corkscrew", "alpine-2", "g-track-1")),
        *((n, True) for n in ("b-speedway", "g-speedway", "michigan", "forza")),
    ],
)
def test_very_fast_tracks_are_the_ones_the_car_reaches_over_60_on(name, very_fast) -> None:
    """The default list (at most 56.8 m/s, g-track-2) is not very fast, nor demanding: none of
    the new rules runs there; the ovals and forza (64 to 69 m/s) are."""
    env = _env(name, laps=1)
    base = env.unwrapped
    plan = TrackPlan(base.track, DriverProfile().resolved(), base.car.mu, car=base.car)
    env.close()
    reach = float(np.max(reachable_speed(plan.speed, plan.step_m, base.car)))
    assert plan.very_fast is very_fast
    assert (reach > VERY_FAST_MPS) is very_fast
    if not very_fast:
        assert not plan.demanding and reach < VERY_FAST_MPS - 3.0


@pytest.mark.parametrize(
    ("name", "race"),
    [("b-speedway", 9), ("g-speedway", 6), ("g-speedway", 9), ("michigan", 1), ("forza", 9)],
)
def test_the_races_that_spun_at_50_ms_stay_on(name, race) -> None:
    """Braking 0.1 to 0.6 at 50 to 54 m/s with the wheel a step or two off centre spun the car
    in these races; braked as on a fast braking zone, they drive their two laps."""
    env = _env(name)
    _, info = drive_race(env, race, DriverProfile())
    env.close()
    assert info["finished"] and not info["off_track"]


def test_ole_road_1s_r300_is_held_with_the_wheel_corrected_within_a_step(monkeypatch) -> None:
    """Race 2 of ole-road-1 (demanding), lap 2: at 47 m/s in the R300 after 7400 m he held
    0.04 for a second where he wanted 0.057 and ran wide off the track (7855 m). Correcting
    the wheel once it is 0.6 of a step off, he drives both laps; without it (the slack as
    before) he leaves there again."""
    env = _env("ole-road-1")
    _, info = drive_race(env, 2, DriverProfile())
    monkeypatch.setattr(scripted, "FAST_STEER_SLACK_STEPS", math.inf)
    _, before = drive_race(env, 2, DriverProfile())
    env.close()
    assert info["finished"] and not info["off_track"]
    assert before["off_track"] and 7700.0 < before["progress_m"] < 7900.0
