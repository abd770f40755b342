"""pymunk: a rigid-body car with tyre forces on E-Track 5 whose edges are walls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hydra import compose, initialize_config_module
from hypothesis import given
from hypothesis import strategies as st

from macrolab import registry
from macrolab.errors import ConfigError, DataFileError, MacrolabError
from macrolab.simulators.noise import noise_wrappers
from macrolab.simulators.pymunk_car import GRAVITY_MPS2, PymunkCarEnv, _friction_circle, make_env
from macrolab.units import DRIVING_MOVEMENTS, TICK_S

pytestmark = pytest.mark.filterwarnings("ignore:.*infinity.*:UserWarning")

FULL_THROTTLE = np.array([0.0, 1.0, 0.0], np.float32)
COAST = np.array([0.0, 0.0, 0.0], np.float32)


def _features(env: PymunkCarEnv, observation: np.ndarray) -> dict[str, float]:
    return dict(zip(env.feature_names, observation.tolist(), strict=True))


def _follow_centre(env: PymunkCarEnv, observation: np.ndarray, target_mps: float) -> np.ndarray:
    """Curvature feed-forward plus heading / lateral feedback, bang-bang speed control."""
    f = _features(env, observation)
    feed_forward = math.atan(env.car.wheelbase_m * f["curvature_1pm"]) / env.car.steer_lock_rad
    steer = feed_forward - 0.05 * f["lateral_m"] - 1.0 * f["heading_error_rad"]
    accel = 1.0 if f["speed_mps"] < target_mps else 0.0
    return np.array([np.clip(steer, -1, 1), accel, 0.0], np.float32)


@pytest.fixture(scope="module")
def env() -> PymunkCarEnv:
    return PymunkCarEnv()


def test_passes_gymnasium_check_env_and_exposes_the_interface():
    env = PymunkCarEnv(render_mode="rgb_array", render_size_px=200)
    check_env(env, skip_render_check=False)
    assert env.movement_names == DRIVING_MOVEMENTS
    assert env.tick_ms == 20
    assert env.observation_space.shape == (len(env.feature_names),)
    assert env.feature_names == (
        "progress_m",
        "progress_frac",
        "lateral_m",
        "lateral_frac",
        "heading_error_rad",
        "speed_mps",
        "lateral_speed_mps",
        "yaw_rate_radps",
        "wheel_angle_rad",
        "curvature_1pm",
        "curvature_ahead_25m_1pm",
        "curvature_ahead_50m_1pm",
        "curvature_ahead_100m_1pm",
    )
    assert env.track.length_m == pytest.approx(1621.73, abs=0.01)
    env.close()


def test_same_seed_same_episode_whatever_ran_before():
    def run(env: PymunkCarEnv, seed: int, ticks: int) -> tuple[np.ndarray, dict]:
        observation, _ = env.reset(seed=seed)
        observations = [observation]
        for tick in range(ticks):
            steer = 0.05 * math.sin(tick / 25.0)
            observation, _, terminated, truncated, info = env.step(
                np.array([steer, 1.0, 0.0], np.float32)
            )
            observations.append(observation)
            if terminated or truncated:
                break
        return np.array(observations), info

    first = PymunkCarEnv(terminate_off_track=False)
    second = PymunkCarEnv(terminate_off_track=False)
    run(second, 5, 500)  # an episode with wall hits first must not change the next one
    a, info_a = run(first, 0, 450)
    b, info_b = run(second, 0, 450)
    assert info_a["off_track_events"] >= 1  # the compared run includes wall contacts
    np.testing.assert_array_equal(a, b)
    assert info_a == info_b


def test_full_throttle_on_the_straight_reaches_the_speed_the_parameters_predict(env):
    env.reset(seed=0)
    for _ in range(150):
        observation, _, terminated, _, info = env.step(FULL_THROTTLE)
        assert not terminated
    # Oracle: the documented longitudinal model, integrated as pymunk does (v += F / m dt).
    car = env.car
    v, dt, m = 0.0, TICK_S / car.substeps, car.mass_kg
    drag = 0.5 * car.air_density_kgpm3 * car.drag_area_m2
    for _ in range(150 * car.substeps):
        drive = min(car.max_drive_force_n, car.power_w / max(v, 1.0))
        rolling = min(car.rolling_coefficient * m * GRAVITY_MPS2, m * v / dt) if v > 0 else 0.0
        v += (drive - drag * v * v - rolling) / m * dt
    assert info["speed_mps"] == pytest.approx(v, rel=1e-9)
    assert v > 20.0  # 3 s at full throttle
    f = _features(env, observation)
    assert f["lateral_m"] == pytest.approx(0.0, abs=1e-9)
    assert f["heading_error_rad"] == pytest.approx(0.0, abs=1e-9)


def test_braking_stops_the_car_without_reversing(env):
    env.reset(seed=0)
    for _ in range(100):
        env.step(FULL_THROTTLE)
    for _ in range(150):
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        assert info["forward_speed_mps"] >= -1e-9
    assert info["speed_mps"] < 1e-6


def test_hitting_a_wall_ends_the_episode_and_costs_speed():
    env = PymunkCarEnv(start_speed_mps=30.0)
    env.reset(seed=0)
    speeds = []
    for _ in range(500):  # straight on into the outside wall of the first left bend
        _, _, terminated, _, info = env.step(COAST)
        speeds.append(info["speed_mps"])
        if terminated:
            break
    assert terminated and info["off_track"] and not info["finished"]
    assert info["lateral_m"] < -env.track.half_width_m + env.car.width_m  # at the right wall
    # Coasting loses ~0.03 m/s per tick to drag and engine braking; the impact far more.
    assert speeds[-2] - speeds[-1] > 1.0


def test_a_wall_is_reported_and_physical_when_it_does_not_end_the_episode():
    env = PymunkCarEnv(start_speed_mps=30.0, terminate_off_track=False)
    env.reset(seed=0)
    hits, max_lateral = 0, 0.0
    for _ in range(400):
        _, _, terminated, _, info = env.step(np.array([-0.3, 0.0, 0.0], np.float32))
        assert not terminated
        hits += info["off_track"]
        max_lateral = max(max_lateral, abs(info["lateral_m"]))
    assert hits >= 1 and info["off_track_events"] >= hits
    assert max_lateral < env.track.half_width_m  # the wall holds the car on the track
    assert info["speed_mps"] < 20.0  # scraping along the wall scrubs speed


def test_a_bend_too_fast_slides_wide_and_slower_does_not():
    def first_bend(target_mps: float) -> dict:
        env = PymunkCarEnv(start_speed_mps=target_mps, end_m=480.0)
        observation, _ = env.reset(seed=0)
        for _ in range(2000):
            observation, _, terminated, truncated, info = env.step(
                _follow_centre(env, observation, target_mps)
            )
            if terminated or truncated:
                return info
        raise AssertionError("episode did not end")

    slow = first_bend(28.0)
    assert slow["finished"] and not slow["off_track"]
    fast = first_bend(40.0)  # sqrt(mu g R) = 34 m/s on the R100 of t1
    assert fast["off_track"] and not fast["finished"]
    assert fast["lateral_m"] < 0  # wide: the outside of a left bend is to the right


def test_section_time_is_reported_when_the_section_is_finished():
    env = PymunkCarEnv(start_m=10.0, end_m=60.0, start_speed_mps=25.0)
    env.reset(seed=0)
    for _ in range(1000):
        _, _, terminated, truncated, info = env.step(COAST)
        if terminated or truncated:
            break
        assert info["section_time_s"] is None
    assert info["finished"] and terminated
    # 50 m coasting from 25 m/s against engine braking, drag and rolling resistance (1.28 m/s^2
    # at 25 m/s): 25 t - 1.28 t^2 / 2 = 50 gives t = 2.12 s.
    assert info["section_time_s"] == pytest.approx(2.117, abs=0.01)


def test_named_section_and_hydra_config():
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(
            overrides=[
                "+simulator=pymunk",
                "simulator.section=t1_to_t3",
                "simulator.car.mu=1.0",
                "+simulator.action_noise_std.steer=0.01",  # a new key: + (Hydra struct mode)
            ]
        )
    noisy = registry.build("simulator", cfg.simulator)
    assert noise_wrappers(noisy) == ["action_noise_std"]
    env = noisy.unwrapped
    assert isinstance(env, PymunkCarEnv)
    assert env.car.mu == 1.0 and env.car.mass_kg == 1150.0
    section = env.track.section("t1_to_t3")
    assert env.start_m == section.start_m
    assert env.section_length_m == pytest.approx(section.end_m - section.start_m)
    _, info = env.reset(seed=0)
    x, y, _ = env.track.pose_at(section.start_m)
    assert (info["x"], info["y"]) == pytest.approx((x, y))


def test_render_rgb_array_draws_track_and_car():
    env = PymunkCarEnv(render_mode="rgb_array", render_size_px=300)
    env.reset(seed=0)
    for _ in range(100):
        env.step(FULL_THROTTLE)
    image = env.render()
    assert image.shape == (300, 300, 3) and image.dtype == np.uint8
    red = (image[..., 0] > 200) & (image[..., 1] < 60) & (image[..., 2] < 60)
    assert red.any()  # the car
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 4


@pytest.mark.parametrize(
    ("overrides", "error", "message"),
    [
        ({"track": "no_such_track"}, DataFileError, "unknown track"),
        ({"section": "nowhere"}, DataFileError, "no section 'nowhere'"),
        ({"car": {"tyre_b": 10.0}}, ConfigError, "simulator.car: unknown key 'tyre_b'"),
        ({"car": {"substeps": 0}}, ConfigError, "simulator.car.substeps"),
        ({"car": {"mu": -1.0}}, ConfigError, "simulator.car.mu"),
        ({"car": {"drive_front_share": 2.0}}, ConfigError, "simulator.car.drive_front_share"),
        ({"start_m": 5000.0}, DataFileError, "start_m"),
        ({"end_m": 5000.0}, DataFileError, "end_m"),
        ({"start_lateral_m": 12.0}, ConfigError, "simulator.start_lateral_m"),
        ({"lookahead_m": [50.0, 25.0]}, ConfigError, "simulator.lookahead_m"),
        ({"action_noise_std": {"throttle": 0.1}}, ConfigError, "action_noise_std"),
    ],
)
def test_bad_config_is_one_clear_error(overrides, error, message):
    with pytest.raises(error, match=message) as caught:
        make_env(**overrides)
    assert isinstance(caught.value, MacrolabError)
    assert "\n" not in str(caught.value)


def test_a_lap_is_timed_and_closes_on_the_start_line():
    env = PymunkCarEnv(laps=1)
    observation, _ = env.reset(seed=0)
    for _ in range(10_000):
        observation, _, terminated, truncated, info = env.step(
            _follow_centre(env, observation, 28.0)
        )
        if terminated or truncated:
            break
    assert info["finished"] and info["off_track_events"] == 0
    assert info["lap_times_s"] == [pytest.approx(info["section_time_s"])]
    assert info["track_position_m"] < 1.0  # just past the start line
    assert 1621.73 / 28.0 < info["section_time_s"] < 1621.73 / 25.0


def test_configured_noise_is_reproducible_by_seed():
    def run(seed: int) -> np.ndarray:
        env = make_env(
            start_speed_mps=20.0,
            action_noise_std={"steer": 0.05},
            start_noise_std={"lateral_m": 0.5},
        )
        observation, _ = env.reset(seed=seed)
        observations = [observation]
        for _ in range(50):
            observations.append(env.step(COAST)[0])
        return np.array(observations)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


@given(
    fx=st.floats(-5e4, 5e4, allow_nan=False),
    fy=st.floats(-5e4, 5e4, allow_nan=False),
    limit=st.floats(1.0, 2e4, allow_nan=False),
)
def test_friction_circle_caps_the_force_and_keeps_its_direction(fx, fy, limit):
    gx, gy = _friction_circle(fx, fy, limit)
    assert math.hypot(gx, gy) <= limit * (1 + 1e-12) or (gx, gy) == (fx, fy)
    if math.hypot(fx, fy) <= limit:
        assert (gx, gy) == (fx, fy)
    else:
        assert math.hypot(gx, gy) == pytest.approx(limit)
        assert gx * fy == pytest.approx(gy * fx, abs=1e-6 * limit * limit)  # same direction
        assert gx * fx >= 0 and gy * fy >= 0


def test_a_start_pose_is_refused_in_one_line_by_a_simulator_that_cannot_start_part_way():
    """Exploring starts need ``sample_start`` and ``_start_at``; the pymunk car has neither."""
    from macrolab.simulators.base import ExploringStartSimulator

    env = PymunkCarEnv(end_m=200.0)
    assert not isinstance(env, ExploringStartSimulator)
    with pytest.raises(MacrolabError, match="cannot start part-way along its section"):
        env.reset(seed=0, options={"start_pose": {"progress_m": 50.0}})
