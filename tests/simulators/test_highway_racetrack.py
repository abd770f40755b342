"""highway_racetrack: highway-env's racetrack-v0 behind the [steer, accel, brake] interface."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hydra import compose, initialize_config_module
from hypothesis import example, given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.simulators.highway_racetrack import HighwayRacetrackEnv, make_env
from macrolab.units import DRIVING_MOVEMENTS, TICK_S

pytestmark = pytest.mark.filterwarnings("ignore:.*infinity.*:UserWarning")

FULL_THROTTLE = np.array([0.0, 1.0, 0.0], np.float32)
COAST = np.array([0.0, 0.0, 0.0], np.float32)


def _features(env: HighwayRacetrackEnv, observation: np.ndarray) -> dict[str, float]:
    return dict(zip(env.feature_names, observation.tolist(), strict=True))


def _follow_centre(env: HighwayRacetrackEnv, observation: np.ndarray, target_mps: float):
    """A simple line follower: curvature feed-forward plus heading and lateral feedback."""
    f = _features(env, observation)
    feed_forward = math.atan(highway_wheelbase() * f["curvature_1pm"]) / env.max_steering_rad
    steer = feed_forward - 0.3 * f["lateral_m"] - 1.5 * f["heading_error_rad"]
    accel = 1.0 if f["speed_mps"] < target_mps else 0.0
    return np.array([np.clip(steer, -1, 1), accel, 0.0], np.float32)


def highway_wheelbase() -> float:
    # highway-env's kinematic car turns at speed * sin(beta) / (L / 2), beta = atan(tan(d) / 2):
    # for small angles the path curvature is d / L.
    from highway_env.vehicle.kinematics import Vehicle

    return Vehicle.LENGTH


def test_passes_gymnasium_check_env_and_exposes_the_interface():
    env = HighwayRacetrackEnv(render_mode="rgb_array", render_size_px=200)
    check_env(env, skip_render_check=False)
    assert env.movement_names == DRIVING_MOVEMENTS
    assert env.tick_ms == 20
    assert env.observation_space.shape == (len(env.feature_names),)
    assert env.feature_names[:6] == (
        "progress_m",
        "progress_frac",
        "lateral_m",
        "lateral_frac",
        "heading_error_rad",
        "speed_mps",
    )
    assert env.feature_names[-3:] == (
        "curvature_ahead_25m_1pm",
        "curvature_ahead_50m_1pm",
        "curvature_ahead_100m_1pm",
    )
    np.testing.assert_array_equal(env.action_space.low, [-1, 0, 0])
    np.testing.assert_array_equal(env.action_space.high, [1, 1, 1])
    env.close()


def test_one_step_is_one_tick_of_highway_time():
    env = HighwayRacetrackEnv(simulation_frequency_hz=100)
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(COAST)
    assert env.highway.time == pytest.approx(10 * TICK_S)
    assert env.highway.steps == 20  # two 10 ms integration steps per tick
    assert info["time_s"] == pytest.approx(0.2)


def test_same_seed_same_episode():
    def run(env: HighwayRacetrackEnv, seed: int) -> tuple[np.ndarray, list]:
        observation, _ = env.reset(seed=seed)
        observations, infos = [observation], []
        rng = np.random.default_rng(7)
        for _ in range(150):
            action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
            observation, _, terminated, truncated, info = env.step(action)
            observations.append(observation)
            infos.append((info["x"], info["y"], info["speed_mps"], info["off_track"]))
            if terminated or truncated:
                break
        return np.array(observations), infos

    first = HighwayRacetrackEnv(terminate_off_track=False)
    second = HighwayRacetrackEnv(terminate_off_track=False)
    run(second, 3)  # a different episode first must not change the next one
    a, info_a = run(first, 11)
    b, info_b = run(second, 11)
    np.testing.assert_array_equal(a, b)
    assert info_a == info_b


def test_full_throttle_on_the_straight_gains_speed_as_the_parameters_predict():
    env = HighwayRacetrackEnv(max_accel_mps2=4.0)
    env.reset(seed=0)
    for _ in range(100):
        observation, _, terminated, _, info = env.step(FULL_THROTTLE)
        assert not terminated
    # highway-env's kinematic car: v += a dt, no drag.
    assert info["speed_mps"] == pytest.approx(4.0 * 100 * TICK_S)
    f = _features(env, observation)
    assert f["progress_m"] == pytest.approx(0.5 * 4.0 * (100 * TICK_S) ** 2, rel=0.02)
    assert f["lateral_m"] == pytest.approx(0.0, abs=1e-9)


def test_speed_is_capped_and_braking_stops_without_reversing():
    env = HighwayRacetrackEnv(start_speed_mps=3.0, max_speed_mps=10.0)
    env.reset(seed=0)
    for _ in range(40):  # 5 m/s^2 stops 3 m/s in 30 ticks
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        assert info["speed_mps"] >= 0.0
    assert info["speed_mps"] == 0.0
    for _ in range(200):
        _, _, terminated, _, info = env.step(FULL_THROTTLE)
        if terminated:
            break
    assert info["speed_mps"] <= 10.0 + 1e-9


def test_positive_steer_turns_left():
    env = HighwayRacetrackEnv(start_speed_mps=10.0)
    env.reset(seed=0)
    for _ in range(20):
        observation, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0], np.float32))
    f = _features(env, observation)
    assert info["heading_rad"] > 0.1
    assert f["lateral_m"] > 0.2 and f["heading_error_rad"] > 0.1
    assert f["yaw_rate_radps"] > 0 and f["wheel_angle_rad"] == pytest.approx(
        0.5 * env.max_steering_rad, rel=1e-6
    )


def test_section_time_is_reported_when_the_section_is_finished():
    env = HighwayRacetrackEnv(start_m=5.0, end_m=45.0, start_speed_mps=10.0)
    env.reset(seed=0)
    for _ in range(1000):
        _, _, terminated, truncated, info = env.step(COAST)
        if terminated or truncated:
            break
        assert info["section_time_s"] is None
    assert terminated and info["finished"] and not info["off_track"]
    assert info["section_time_s"] == pytest.approx(40.0 / 10.0, abs=1e-6)  # interpolated


def test_a_lap_with_a_line_follower_closes_and_times_the_lap():
    env = HighwayRacetrackEnv(laps=1)
    observation, _ = env.reset(seed=0)
    for _ in range(5000):
        observation, _, terminated, truncated, info = env.step(
            _follow_centre(env, observation, target_mps=12.0)
        )
        assert not info["off_track"]
        if terminated or truncated:
            break
    assert info["finished"]
    assert info["lap_times_s"] == [pytest.approx(info["section_time_s"])]
    assert info["progress_m"] == pytest.approx(env.centreline.length_m, abs=2.0)
    # 364 m at up to 12 m/s from rest: a little over 364 / 12 s.
    assert 364.0 / 12.0 < info["section_time_s"] < 40.0


def test_leaving_the_road_ends_or_is_reported():
    ending = HighwayRacetrackEnv(start_speed_mps=10.0)
    ending.reset(seed=0)
    for _ in range(200):
        _, _, terminated, _, info = ending.step(np.array([1.0, 0.0, 0.0], np.float32))
        if terminated:
            break
    assert terminated and info["off_track"] and abs(info["lateral_m"]) > 5.0

    reporting = HighwayRacetrackEnv(start_speed_mps=10.0, terminate_off_track=False)
    reporting.reset(seed=0)
    events = []
    for _ in range(100):
        _, _, terminated, _, info = reporting.step(np.array([1.0, 0.0, 0.0], np.float32))
        assert not terminated
        events.append(info["off_track"])
    assert any(events) and info["off_track_events"] >= 1


def test_render_rgb_array_draws_the_road():
    env = HighwayRacetrackEnv(render_mode="rgb_array", render_size_px=200)
    env.reset(seed=0)
    for _ in range(5):
        env.step(FULL_THROTTLE)
    image = env.render()
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 3
    env.close()


def test_built_from_hydra_config_by_name():
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(overrides=["+simulator=highway_racetrack", "simulator.laps=2"])
    env = registry.build("simulator", cfg.simulator)
    assert isinstance(env, HighwayRacetrackEnv)
    assert env.env_id == "racetrack-v0" and env.lookahead_m == (25.0, 50.0, 100.0)
    assert env.section_length_m == pytest.approx(2 * env.centreline.length_m)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"env_id": "highway-v0"}, "simulator.env_id"),
        ({"simulation_frequency_hz": 30}, "simulation_frequency_hz"),
        ({"start_m": 1000.0}, "simulator.start_m"),
        ({"max_accel_mps2": 0.0}, "max_accel_mps2"),
        ({"laps": 0}, "simulator.laps"),
    ],
)
def test_bad_config_is_one_clear_error(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_env(**overrides)


def test_start_offset_is_to_the_left_and_noise_is_reproducible_by_seed():
    env = HighwayRacetrackEnv(start_m=10.0, start_lateral_m=2.0)
    observation, info = env.reset(seed=0)
    assert info["lateral_m"] == pytest.approx(2.0)
    assert info["y"] == pytest.approx(-2.5 + 2.0)  # the straight's centre line is at y = -2.5
    assert _features(env, observation)["lateral_frac"] == pytest.approx(2.0 / 5.0)

    def run(seed: int) -> np.ndarray:
        noisy = make_env(
            start_speed_mps=8.0,
            action_noise_std={"steer": 0.05},
            start_noise_std={"lateral_m": 0.3},
            observation_noise_std={"speed_mps": 0.1},
        )
        observation, _ = noisy.reset(seed=seed)
        observations = [observation]
        for _ in range(50):
            observations.append(noisy.step(COAST)[0])
        return np.array(observations)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_a_section_through_the_start_line():
    env = HighwayRacetrackEnv(start_m=340.0, end_m=30.0, start_speed_mps=10.0)
    length = env.centreline.length_m
    assert env.section_length_m == pytest.approx(length - 340.0 + 30.0)
    observation, _ = env.reset(seed=0)
    for _ in range(2000):
        observation, _, terminated, truncated, info = env.step(
            _follow_centre(env, observation, target_mps=10.0)
        )
        if terminated or truncated:
            break
    assert info["finished"] and not info["off_track"]
    assert info["track_position_m"] == pytest.approx(30.0, abs=1.0)
    assert info["section_time_s"] == pytest.approx(env.section_length_m / 10.0, rel=0.05)


@pytest.mark.parametrize("env_id", ["racetrack-large-v0", "racetrack-oval-v0"])
def test_the_other_racetracks_are_followed_for_a_whole_lap(env_id):
    env = HighwayRacetrackEnv(env_id=env_id)
    observation, _ = env.reset(seed=0)
    for _ in range(10_000):
        observation, _, terminated, truncated, info = env.step(
            _follow_centre(env, observation, target_mps=12.0)
        )
        if terminated or truncated:
            break
    assert info["finished"] and info["off_track_events"] == 0
    assert info["track_position_m"] < 2.0  # back at the start line


@pytest.fixture(scope="module")
def centreline():
    return HighwayRacetrackEnv().centreline


@settings(max_examples=200, deadline=None)
@given(
    s=st.floats(0.0, 364.0, allow_nan=False),
    lateral=st.floats(-4.9, 4.9, allow_nan=False),
    heading_offset=st.floats(-1.0, 1.0, allow_nan=False),
)
# the end of the 55 m arc from 103.7 m, longer than half a circle: highway-env's own local
# coordinates give a negative distance there (found by hypothesis in CI)
@example(s=159.0, lateral=0.0, heading_offset=0.0)
def test_centre_line_projection_round_trips(centreline, s, lateral, heading_offset):
    position, heading = centreline.pose_at(s, lateral)
    hint = centreline.edge_at(s)
    # highway-env's headings turn clockwise in the y-up frame: its +offset is our -offset.
    s_back, lateral_back, heading_error, _ = centreline.project(
        position, heading - heading_offset, hint
    )
    assert s_back == pytest.approx(s, abs=1e-6)
    assert lateral_back == pytest.approx(lateral, abs=1e-6)
    assert heading_error == pytest.approx(heading_offset, abs=1e-9)


def test_all_three_simulators_share_one_interface():
    """``simulator=<name>`` switches by config only: same actions, feature names, info keys."""
    envs = {
        name: registry.build("simulator", {"name": name, "start_speed_mps": 10.0})
        for name in ("track_driving", "pymunk", "highway_racetrack")
    }
    reference = envs["track_driving"]
    _, reference_info = reference.reset(seed=0)
    for name, env in envs.items():
        assert env.feature_names == reference.feature_names, name
        assert env.movement_names == reference.movement_names == DRIVING_MOVEMENTS
        assert env.tick_ms == 20
        assert env.action_space == reference.action_space
        _, info = env.reset(seed=0)
        _, _, _, _, info = env.step(FULL_THROTTLE)
        assert set(reference_info) <= set(info), name
        assert info["speed_mps"] > 10.0 and info["progress_m"] > 0.19, name
