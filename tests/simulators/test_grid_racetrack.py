"""``discretiser=grid_racetrack``: the grid for highway-env's racetrack, composed as a user would."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from macrolab import registry
from macrolab.execution.discretisers import GridDiscretiser
from macrolab.simulators.highway_racetrack import HighwayRacetrackEnv

pytestmark = pytest.mark.filterwarnings("ignore:.*infinity.*:UserWarning")


def _compose() -> tuple[HighwayRacetrackEnv, GridDiscretiser]:
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(
            config_name="train",
            overrides=["simulator=highway_racetrack", "discretiser=grid_racetrack"],
        )
    env = registry.build("simulator", cfg.simulator)
    # As macrolab-train builds it: feature names and section length come from the simulator.
    disc = registry.build(
        "discretiser",
        cfg.discretiser,
        feature_names=env.feature_names,
        section_length_m=env.section_length_m,
    )
    return env, disc


def test_composes_with_the_racetrack_simulator_and_bins_its_features() -> None:
    env, disc = _compose()
    assert isinstance(env, HighwayRacetrackEnv) and isinstance(disc, GridDiscretiser)
    assert disc.features == ("progress_frac", "lateral_m", "heading_error_rad", "speed_mps")
    assert disc.n_states == 20 * 5 * 5 * 6
    spec = disc.spec()
    half_width = max(edge.half_width_m for edge in env.centreline.edges)
    assert max(abs(e) for e in spec["lateral_m"]) < half_width  # every lateral bin is on the road
    assert max(spec["speed_mps"]) < env.max_speed_mps  # and every speed bin reachable


def test_a_lap_at_speed_crosses_the_bins_the_grid_is_made_of() -> None:
    """A centre-line follower accelerating to 30 m/s: every progress bin of the lap, speed bins
    from rest up to 26-32 m/s, heading aligned on the straights and turned both ways in the
    left and right bends."""
    env, disc = _compose()
    from highway_env.vehicle.kinematics import Vehicle

    names = list(env.feature_names)
    observation, _ = env.reset(seed=0)
    bins: list[dict[str, int]] = [disc.bin_of(disc(observation))]
    for _ in range(2000):
        f = dict(zip(names, observation.tolist(), strict=True))
        steer = math.atan(Vehicle.LENGTH * f["curvature_1pm"]) / env.max_steering_rad
        steer -= 0.3 * f["lateral_m"] + 1.5 * f["heading_error_rad"]
        accel = 1.0 if f["speed_mps"] < 30.0 else 0.0
        action = np.array([np.clip(steer, -1, 1), accel, 0.0], np.float32)
        observation, _, terminated, truncated, info = env.step(action)
        bins.append(disc.bin_of(disc(observation)))
        if terminated or truncated:
            break
    assert info["finished"]
    seen = {name: {b[name] for b in bins} for name in disc.features}
    assert seen["progress_frac"] == set(range(20))
    assert seen["speed_mps"] >= {0, 1, 2, 3, 4}
    assert seen["heading_error_rad"] >= {1, 2, 3}
    # More states than progress bins: speed and heading split the lap further.
    assert len({tuple(b.values()) for b in bins}) > 20
