"""The built-in simulator: gymnasium contract, car physics against the parameters, timing."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hydra import compose, initialize_config_module

import macrolab
from macrolab import registry
from macrolab.errors import ConfigError, DataFileError
from macrolab.simulators.track_driving import compiled
from macrolab.simulators.track_driving.car import (
    CarParameters,
    cornering_speed_mps,
    top_speed_mps,
)
from macrolab.simulators.track_driving.env import TrackDrivingEnv, make_env
from macrolab.tracks import Segment, Track
from macrolab.units import GRAVITY_MPS2

T1_START_M = 100.0
T1_END_M = 100.0 + math.radians(132.5) * 100.0


def follow(features: np.ndarray, names: tuple[str, ...], target_speed: float) -> np.ndarray:
    """A simple line-following driver: curvature feed-forward, lateral and heading feedback."""
    f = dict(zip(names, features, strict=True))
    car = CarParameters()
    steer = (
        f["curvature_1pm"] * car.wheelbase_m / car.steer_lock_rad
        - 0.08 * f["lateral_m"]
        - 1.0 * f["heading_error_rad"]
    )
    error = target_speed - f["speed_mps"]
    return np.array(
        [np.clip(steer, -1, 1), np.clip(0.5 * error, 0, 1), np.clip(-0.5 * error, 0, 1)]
    )


def drive(env: TrackDrivingEnv, speed_plan, *, seed: int = 0, max_steps: int = 20_000):
    """Run one episode with the line follower at ``speed_plan(progress_m)``; last info."""
    observation, info = env.reset(seed=seed)
    for _ in range(max_steps):
        action = follow(observation, env.feature_names, speed_plan(info["progress_m"]))
        observation, _, terminated, truncated, info = env.step(action.astype(np.float32))
        if terminated or truncated:
            return info
    raise AssertionError("episode did not end")


def test_passes_gymnasium_check_env_and_exposes_names() -> None:
    env = TrackDrivingEnv(start_speed_mps=10.0)
    check_env(env, skip_render_check=True)
    assert env.movement_names == ("steer", "accel", "brake")
    assert env.tick_ms == 20
    assert env.feature_names == compiled.FEATURE_NAMES
    assert env.observation_space.shape == (len(env.feature_names),)
    assert env.action_space.low.tolist() == [-1, 0, 0] and env.action_space.high.tolist() == [
        1,
        1,
        1,
    ]


def test_registered_with_gymnasium_and_built_from_hydra_config() -> None:
    assert "macrolab/TrackDriving-v0" in gym.registry
    made = gym.make("macrolab/TrackDriving-v0", laps=2)
    assert isinstance(made.unwrapped, TrackDrivingEnv)
    assert made.unwrapped.section_length_m == pytest.approx(2 * 1621.73, abs=0.01)
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(overrides=["+simulator=track_driving", "simulator.car.mu=1.0"])
    env = registry.build("simulator", cfg.simulator)
    assert isinstance(env, TrackDrivingEnv) and env.car.mu == 1.0
    assert env.track.name == "E-Track 5"
    assert macrolab.__version__


def test_full_throttle_on_a_straight_reaches_the_predicted_top_speed() -> None:
    car = CarParameters()
    predicted = top_speed_mps(car)
    assert 60 < predicted < 80
    # at top speed, power balances drag and rolling resistance
    drag = 0.5 * car.air_density_kgpm3 * car.drag_area_m2
    assert car.power_w / predicted == pytest.approx(
        drag * predicted**2 + car.rolling_coefficient * car.mass_kg * GRAVITY_MPS2, rel=1e-9
    )
    straight = Track("straight", 20.0, (Segment.straight("long", 20_000.0),), closed=False)
    segments, info = straight.arrays()
    course = compiled.make_course(straight, section_length_m=19_000.0, max_time_s=1_000.0)
    state = compiled.new_state()
    compiled.reset(state, segments, info, course, 0.0, 0.0, 0.0, 0.0)
    status, ticks = compiled.hold(
        state, 0.0, 1.0, 0.0, 10_000, segments, info, car.to_array(), course
    )
    assert status == compiled.RUNNING and ticks == 10_000  # 200 s
    assert compiled.speed_of(state) == pytest.approx(predicted, rel=1e-3)
    assert abs(state[compiled.S_LATERAL]) < 1e-9


def test_acceleration_follows_power_drag_and_rolling_resistance() -> None:
    car = CarParameters()
    straight = Track("straight", 20.0, (Segment.straight("long", 5_000.0),), closed=False)
    segments, info = straight.arrays()
    course = compiled.make_course(straight, section_length_m=4_000.0)
    for speed in (35.0, 50.0):
        state = compiled.new_state()
        compiled.reset(state, segments, info, course, 0.0, speed, 0.0, 0.0)
        compiled.step_tick(state, 0.0, 1.0, 0.0, segments, info, car.to_array(), course)
        resist = 0.5 * 1.2 * 0.8 * speed**2 + car.rolling_coefficient * car.mass_kg * GRAVITY_MPS2
        expected = (car.power_w / speed - resist) / car.mass_kg
        assert (compiled.speed_of(state) - speed) / 0.02 == pytest.approx(expected, rel=0.02)


def test_braking_from_40_mps_stops_at_the_grip_limit() -> None:
    car = CarParameters()
    straight = Track("straight", 20.0, (Segment.straight("long", 1_000.0),), closed=False)
    segments, info = straight.arrays()
    course = compiled.make_course(straight, section_length_m=900.0)
    state = compiled.new_state()
    compiled.reset(state, segments, info, course, 0.0, 40.0, 0.0, 0.0)
    _, ticks = compiled.hold(state, 0.0, 0.0, 1.0, 400, segments, info, car.to_array(), course)
    while compiled.speed_of(state) > 0.0:
        compiled.step_tick(state, 0.0, 0.0, 1.0, segments, info, car.to_array(), course)
    distance = state[compiled.S_PROGRESS]
    # about v^2 / (2 mu g) (the front saturates first, drag helps)
    assert (
        0.85 * 40**2 / (2 * car.mu * GRAVITY_MPS2)
        < distance
        < 1.2 * 40**2 / (2 * car.mu * GRAVITY_MPS2)
    )
    assert state[compiled.S_VX] == 0.0  # stopped, never reversing


def test_a_stall_ends_the_episode_as_leaving_the_track_and_only_when_asked() -> None:
    """Braked to a stop on the track: with ``stall_s`` the episode ends ``stall_s`` after the car
    drops below ``stall_speed_mps``, as leaving the track (``off_track``, ``stalled``); without
    it the car stands there until the time limit."""
    stopping = [0.0, 0.0, 1.0]
    ended = {}
    for stall_s in (None, 1.0):
        env = TrackDrivingEnv(start_speed_mps=10.0, max_time_s=8.0, stall_s=stall_s)
        env.reset(seed=0)
        slow_since = None
        for tick in range(1, 1_000):
            _, _, terminated, truncated, info = env.step(np.array(stopping, np.float32))
            if slow_since is None and info["speed_mps"] < 0.5:
                slow_since = tick
            if terminated or truncated:
                break
        ended[stall_s] = (tick, slow_since, terminated, truncated, info)
    tick, _, terminated, truncated, info = ended[None]
    assert (tick, terminated, truncated) == (400, False, True)  # 8 s: out of time
    assert not info["off_track"] and not info["stalled"]
    tick, slow_since, terminated, truncated, info = ended[1.0]
    assert (
        slow_since < 400 and tick == slow_since + 49
    )  # 50 slow ticks of 20 ms, counting the first
    assert (terminated, truncated, info["status"]) == (True, False, "off_track")
    assert info["off_track"] and info["stalled"] and abs(info["lateral_m"]) < 1.0  # on the track


def test_too_fast_into_the_r100_bend_runs_wide_and_braking_first_pays() -> None:
    limit = cornering_speed_mps(CarParameters(), 100.0)
    assert 33 < limit < 38
    env = TrackDrivingEnv(start_m=0.0, end_m=T1_END_M + 20.0, start_speed_mps=42.0)
    flat_out = drive(env, lambda s: 42.0)
    assert flat_out["off_track"] and not flat_out["finished"]
    assert T1_START_M < flat_out["progress_m"] < T1_END_M
    assert flat_out["lateral_m"] < -10.0  # ran wide: out to the right of a left bend
    braked = drive(env, lambda s: 42.0 if s < 30.0 else 28.0)
    assert braked["finished"] and braked["off_track_events"] == 0
    slow = TrackDrivingEnv(start_m=0.0, end_m=T1_END_M + 20.0, start_speed_mps=28.0)
    assert drive(slow, lambda s: 28.0)["finished"]


def test_full_lock_at_speed_is_violent_and_small_steering_is_smooth() -> None:
    car = CarParameters()
    env = TrackDrivingEnv(start_speed_mps=30.0, terminate_off_track=False)
    env.reset(seed=0)
    headings = []
    for _ in range(50):  # one second of full left lock
        _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        headings.append(info["heading"])
        if len(headings) == 25:
            features = dict(zip(env.feature_names, env._features(), strict=True))
            lateral_accel = features["speed_mps"] * features["yaw_rate_radps"]
            assert lateral_accel > 0.8 * car.mu * GRAVITY_MPS2  # at the grip limit within 0.5 s
            assert features["lateral_speed_mps"] < -2.0  # the car slides (body slip)
            assert features["wheel_angle_rad"] == pytest.approx(car.steer_lock_rad)
            assert math.degrees(headings[-1]) > 10.0
    assert math.degrees(headings[-1]) > 30.0
    assert info["speed_mps"] < 27.0  # the front tyres scrub far past their peak slip
    assert info["lateral_m"] > 3.0

    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(np.array([0.05, 0.3, 0.0], np.float32))
    features = dict(zip(env.feature_names, env._features(), strict=True))
    kinematic_yaw_rate = info["speed_mps"] * math.tan(0.05 * car.steer_lock_rad) / car.wheelbase_m
    assert features["yaw_rate_radps"] == pytest.approx(kinematic_yaw_rate, rel=0.3)
    assert abs(features["lateral_speed_mps"]) < 0.5


def test_lap_and_section_timing() -> None:
    env = TrackDrivingEnv(laps=2, start_speed_mps=25.0)
    info = drive(env, lambda s: 25.0)
    assert info["finished"] and info["status"] == "finished"
    assert len(info["lap_times_s"]) == 2
    assert info["section_time_s"] == pytest.approx(sum(info["lap_times_s"]))
    # interpolated inside the last tick, close to distance / speed
    assert info["lap_times_s"][1] == pytest.approx(1621.73 / 25.0, rel=0.03)
    assert info["section_time_s"] <= info["time_s"] < info["section_time_s"] + 0.02
    assert info["section_time_s"] * 50 != pytest.approx(round(info["section_time_s"] * 50))


def test_a_section_through_the_start_line_and_a_named_section() -> None:
    env = TrackDrivingEnv(start_m=1500.0, end_m=50.0, start_speed_mps=20.0)
    assert env.section_length_m == pytest.approx(1621.73 - 1500.0 + 50.0, abs=0.01)
    info = drive(env, lambda s: 20.0)
    assert info["finished"] and info["track_position_m"] == pytest.approx(50.0, abs=0.5)
    named = TrackDrivingEnv(section="t1_to_t3")
    assert (named.start_m, named.end_m) == (50.0, 710.865)


def test_off_track_events_are_counted_when_not_terminating() -> None:
    env = TrackDrivingEnv(start_speed_mps=20.0, terminate_off_track=False, max_time_s=8.0)
    env.reset(seed=0)
    offs = []
    for i in range(400):
        steer = 1.0 if i < 120 else -0.3
        _, _, terminated, truncated, info = env.step(np.array([steer, 0.5, 0.0], np.float32))
        offs.append(info["off_track"])
        if terminated or truncated:
            break
    assert truncated and not terminated and info["status"] == "timeout"
    assert any(offs)
    transitions = int(sum(1 for a, b in zip([False, *offs], offs, strict=False) if b and not a))
    assert info["off_track_events"] == transitions >= 1


def test_deterministic_per_seed_with_noise_and_identical_without() -> None:
    def rollout(env: gym.Env, seed: int) -> np.ndarray:
        observation, _ = env.reset(seed=seed)
        rows = [observation]
        for i in range(150):
            action = np.array([0.2 * math.sin(i / 10), 0.8, 0.0], np.float32)
            observation, *_ = env.step(action)
            rows.append(observation)
        return np.array(rows)

    noisy = make_env(
        start_speed_mps=20.0,
        action_noise_std={"steer": 0.05},
        observation_noise_std={"lateral_m": 0.1},
        start_noise_std={"lateral_m": 0.5},
    )
    assert np.array_equal(rollout(noisy, 3), rollout(noisy, 3))
    assert not np.array_equal(rollout(noisy, 3), rollout(noisy, 4))
    clean = TrackDrivingEnv(start_speed_mps=20.0)
    assert np.array_equal(rollout(clean, 3), rollout(clean, 4))


def test_env_and_compiled_path_are_one_model() -> None:
    env = TrackDrivingEnv(start_speed_mps=15.0)
    segments, info, car, course = env.compiled_arrays()
    env.reset(seed=0)
    state = compiled.new_state()
    compiled.reset(state, segments, info, course, 0.0, 15.0, 0.0, 0.0)
    out = np.zeros(len(env.feature_names))
    for i in range(200):
        action = (0.3 * math.sin(i / 15), 0.7, 0.1 if i % 40 == 0 else 0.0)
        observation, *_ = env.step(np.array(action, np.float32))
        compiled.step_tick(
            state, *(float(np.float32(a)) for a in action), segments, info, car, course
        )
        compiled.observe(state, segments, info, course, out)
        assert np.array_equal(observation, out.astype(np.float32))
    held = compiled.new_state()
    compiled.reset(held, segments, info, course, 0.0, 15.0, 0.0, 0.0)
    again = held.copy()
    assert compiled.hold(held, 0.1, 0.5, 0.0, 30, segments, info, car, course) == (
        compiled.RUNNING,
        30,
    )
    for _ in range(30):
        compiled.step_tick(again, 0.1, 0.5, 0.0, segments, info, car, course)
    assert np.array_equal(held, again)


def test_render_rgb_array_draws_track_car_and_trail() -> None:
    env = TrackDrivingEnv(start_speed_mps=20.0, render_mode="rgb_array", render_size_px=300)
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.array([0.0, 1.0, 0.0], np.float32))
    frame = env.render()
    assert frame.shape == (300, 300, 3) and frame.dtype == np.uint8
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    orange = (frame[..., 0] > 240) & (abs(frame[..., 1].astype(int) - 120) < 10)
    assert red.sum() > 3 and orange.sum() > 10
    env.close()


def test_human_window_opens_headless() -> None:
    env = TrackDrivingEnv(start_speed_mps=20.0, render_mode="human", render_size_px=120)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.0, 1.0, 0.0], np.float32))
    assert env.render() is None
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (
            {"car": {"mass": 1000}},
            ConfigError,
            r"simulator.car: unknown key 'mass'; accepted keys: .*mass_kg",
        ),
        ({"car": {"mu": -1}}, ConfigError, r"simulator.car.mu must be > 0"),
        (
            {"section": "nope"},
            DataFileError,
            r"no section 'nope'; known sections: default, first_half",
        ),
        (
            {"end_m": 2000.0},
            DataFileError,
            r"simulator: end_m 2000.0 m is past the end of the track",
        ),
        ({"end_m": -10.0}, DataFileError, r"simulator: end_m -10.0 m is before the start line"),
        ({"laps": 0}, ConfigError, r"simulator.laps must be a whole number >= 1"),
        ({"render_mode": "ascii"}, ConfigError, r"simulator.render_mode must be one of"),
        (
            {"action_noise_std": {"wheel": 0.1}},
            ConfigError,
            r"unknown name 'wheel'; expected one of: steer",
        ),
        ({"track": "no_such_track"}, DataFileError, r"unknown track; built-in tracks: e_track_5"),
        ({"stall_s": 0.0}, ConfigError, r"simulator.stall_s must be null or > 0 s, got 0.0"),
        ({"stall_speed_mps": -1.0}, ConfigError, r"simulator.stall_speed_mps must be >= 0"),
        ({"stall_s": "1 s"}, ConfigError, r"simulator.stall_s must be null or > 0 s, got '1 s'"),
        ({"stall_speed_mps": None}, ConfigError, r"simulator.stall_speed_mps must be >= 0"),
    ],
)
def test_bad_configuration_gets_one_line(kwargs, error, message) -> None:
    with pytest.raises(error, match=message):
        make_env(**kwargs)


def test_a_start_pose_starts_part_way_and_progress_counts_on_from_it() -> None:
    """``reset(options={"start_pose": ...})``: the car at that progress, offset, speed and
    heading; the section still ends where it ends; the next plain reset is on the line."""
    env = TrackDrivingEnv(start_m=0.0, end_m=T1_END_M)
    pose = {"progress_m": T1_START_M - 40.0, "lateral_m": 2.0, "speed_mps": 20.0}
    _, info = env.reset(seed=0, options={"start_pose": pose})
    assert info["progress_m"] == pytest.approx(T1_START_M - 40.0, abs=1e-9)
    assert info["lateral_m"] == pytest.approx(2.0, abs=1e-9)
    assert info["speed_mps"] == pytest.approx(20.0)
    x, y, heading = env.track.pose_at(T1_START_M - 40.0, 2.0)
    assert (info["x"], info["y"], info["heading_rad"]) == pytest.approx((x, y, heading))
    ticks = 0
    while True:
        features, _, terminated, truncated, info = env.step(
            follow(env.unwrapped._features(), env.feature_names, 20.0)
        )
        ticks += 1
        if terminated or truncated:
            break
    assert info["finished"] and info["progress_m"] >= T1_END_M
    # 40 m of straight and the bend at about 20 m/s, not the whole section from a standstill
    assert ticks * 0.02 < (40.0 + T1_END_M - T1_START_M) / 15.0
    _, info = env.reset(seed=0)
    assert info["progress_m"] == 0.0 and info["speed_mps"] == 0.0


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        ({"progress_m": -1.0}, r"progress_m must be in \[0, "),
        ({"progress_m": 1e6}, r"progress_m must be in \[0, "),
        ({"lateral_m": 1.0}, "must map progress_m"),
        ({"progress_m": 5.0, "spin": 1.0}, "must map progress_m"),
        ({"progress_m": "far"}, "must map progress_m"),
    ],
)
def test_a_bad_start_pose_is_one_line(pose, message) -> None:
    env = TrackDrivingEnv(end_m=200.0)
    with pytest.raises(ConfigError, match=message):
        env.reset(seed=0, options={"start_pose": pose})


def test_sample_start_draws_poses_on_the_track_below_the_grip_limited_speed() -> None:
    """Exploring starts (``sample_start``): uniform along the section, on the middle half of
    the track, aligned, at 50-100% of the grip-limited speed; the same draws, the same poses."""
    from macrolab.simulators.track_driving.car import grip_limited_speeds

    env = TrackDrivingEnv(start_m=0.0, end_m=T1_END_M)
    poses = [env.sample_start(np.random.default_rng(k)) for k in range(200)]
    assert poses[:5] == [env.sample_start(np.random.default_rng(k)) for k in range(5)]
    progress = np.array([p.progress_m for p in poses])
    assert progress.min() >= 0.0 and progress.max() < T1_END_M
    assert progress.min() < 0.1 * T1_END_M and progress.max() > 0.9 * T1_END_M
    half = env.track.half_width_m
    assert all(abs(p.lateral_m) <= 0.5 * half and p.heading_rad == 0.0 for p in poses)
    car = env.car
    steps = np.arange(0.0, T1_END_M + 501.0)
    limit = grip_limited_speeds(car, [env.track.curvature_at(s) for s in steps], 1.0)
    for pose in poses:
        cap = float(np.interp(pose.progress_m, steps, limit))
        assert 0.5 * cap - 1e-9 <= pose.speed_mps <= cap + 1e-9
    in_bend = [p for p in poses if T1_START_M + 10 < p.progress_m < T1_END_M - 10]
    assert in_bend and max(p.speed_mps for p in in_bend) <= cornering_speed_mps(car, 100.0)
    for pose in poses[:20]:  # each one is a start the simulator takes, on the track
        _, info = env.reset(seed=0, options={"start_pose": pose})
        assert not info["off_track"]


def test_grip_limited_speeds_respect_bends_braking_and_the_standing_start() -> None:
    from macrolab.simulators.track_driving.car import grip_limited_speeds

    car = CarParameters()
    curvature = np.r_[np.zeros(300), np.full(100, 1 / 50.0), np.zeros(300)]
    speeds = grip_limited_speeds(car, curvature, 1.0, start_speed_mps=0.0)
    assert speeds[0] == 0.0
    assert np.all(speeds <= top_speed_mps(car) + 1e-9)
    assert np.allclose(speeds[300:400], cornering_speed_mps(car, 50.0))
    grip = car.mu * GRAVITY_MPS2
    rises = speeds[1:] ** 2 - speeds[:-1] ** 2
    assert np.all(rises <= 2 * grip * 1.0 + 1e-6)  # no faster than full throttle (<= mu g)
    assert np.all(-rises <= 2 * grip * 1.0 + 1e-6)  # and brakes at mu g at most
    assert speeds[250] > speeds[299] >= cornering_speed_mps(car, 50.0) - 1e-9
