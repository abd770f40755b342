"""The simulator skeleton and the noise wrappers: one set of checks and errors for every
simulator, noise from the simulator's seeded generator in the order it always had, and the
config keys that select the wrappers."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from macrolab import registry
from macrolab.errors import ConfigError, MacrolabError
from macrolab.simulators.base import DrivingEnv
from macrolab.simulators.common import wrapper_attr
from macrolab.simulators.noise import (
    NOISE_KEYS,
    ActionNoise,
    ObservationNoise,
    StartNoise,
    noise_wrappers,
)
from macrolab.simulators.track_driving.env import TrackDrivingEnv

#: The built-in simulators with a config that makes them cheap to build.
SIMULATORS = {
    "track_driving": {"name": "track_driving"},
    "pymunk": {"name": "pymunk"},
    "highway_racetrack": {"name": "highway_racetrack"},
}
DRIVE = np.array([0.1, 0.8, 0.0], np.float32)


@pytest.mark.parametrize("name", list(SIMULATORS))
def test_every_simulator_is_the_skeleton_and_takes_the_noise_keys(name):
    component = registry.get("simulator", name)
    parameters = inspect.signature(component.factory).parameters
    assert set(NOISE_KEYS) <= set(parameters)
    assert issubclass(component.factory.simulator_class, DrivingEnv)
    env = registry.build("simulator", SIMULATORS[name])
    assert isinstance(env, DrivingEnv) and noise_wrappers(env) == []  # no noise: unwrapped


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"render_mode": "ascii"}, "simulator.render_mode must be one of"),
        ({"start_speed_mps": -1.0}, "simulator.start_speed_mps must be"),
        ({"lookahead_m": [50.0, 25.0]}, "simulator.lookahead_m must be increasing"),
        ({"max_time_s": 0}, "simulator.max_time_s must be > 0"),
        ({"end_m": None, "laps": 0}, "simulator.laps must be a whole number >= 1"),
        ({"action_noise_std": {"wheel": 0.1}}, "simulator.action_noise_std: unknown name 'wheel'"),
        ({"observation_noise_std": {"nope": 0.1}}, "simulator.observation_noise_std: unknown"),
        ({"start_noise_std": {"lateral_m": -1}}, "simulator.start_noise_std.lateral_m must be"),
    ],
)
@pytest.mark.parametrize("name", list(SIMULATORS))
def test_the_shared_checks_give_the_same_line_on_every_simulator(name, config, message):
    with pytest.raises(MacrolabError, match=message) as caught:
        registry.build("simulator", {**SIMULATORS[name], **config})
    assert "\n" not in str(caught.value)


def test_the_noise_keys_select_the_wrappers_in_the_order_of_the_draws():
    env = registry.build(
        "simulator",
        {
            "name": "track_driving",
            "action_noise_std": {"steer": 0.05},
            "observation_noise_std": {"lateral_m": 0.1},
            "start_noise_std": {"lateral_m": 0.5},
        },
    )
    assert isinstance(env, ObservationNoise)
    assert isinstance(env.env, ActionNoise) and isinstance(env.env.env, StartNoise)
    assert isinstance(env.unwrapped, TrackDrivingEnv)
    assert noise_wrappers(env) == ["start_noise_std", "action_noise_std", "observation_noise_std"]
    assert wrapper_attr(env, "section_length_m") == env.unwrapped.section_length_m
    assert wrapper_attr(env, "no_such_attribute", 7) == 7
    zero = registry.build("simulator", {"name": "track_driving", "action_noise_std": {"steer": 0}})
    assert noise_wrappers(zero) == []  # an all-zero mapping is no noise


def test_each_wrapper_draws_what_the_simulator_drew_itself():
    """The wrapped simulator's generator gives the noise, in the order reset: start, then
    observation; step: action, then observation (so a seed gives the episode it always gave)."""
    stds = {"lateral_m": 0.5, "speed_mps": 0.0, "heading_rad": 0.01}
    env = registry.build(
        "simulator",
        {"name": "track_driving", "start_speed_mps": 10.0, "start_noise_std": stds,
         "action_noise_std": {"steer": 0.05}, "observation_noise_std": {"speed_mps": 0.1}},
    )  # fmt: skip
    plain = TrackDrivingEnv(start_speed_mps=10.0)
    observation, info = env.reset(seed=3)
    rng = np.random.default_rng(3)
    lateral, speed, heading = rng.normal(0.0, [0.5, 0.0, 0.01])
    clean, clean_info = plain.reset(options={"start_offsets": {"lateral_m": lateral,
                                                               "heading_rad": heading}})  # fmt: skip
    assert info["lateral_m"] == clean_info["lateral_m"] != 0.0
    speed_column = plain.feature_names.index("speed_mps")
    noise = np.zeros(len(plain.feature_names))
    noise[speed_column] = 0.1
    expected = np.float64(clean) + rng.normal(0.0, noise)
    assert np.array_equal(observation, np.clip(expected, *_bounds(plain)).astype(np.float32))

    observation, _, _, _, info = env.step(DRIVE)
    steer = float(DRIVE[0]) + rng.normal(0.0, [0.05, 0.0, 0.0])[0]
    clean, _, _, _, clean_info = plain.step(np.array([steer, DRIVE[1], DRIVE[2]]))
    assert info == clean_info
    expected = np.float64(clean) + rng.normal(0.0, noise)
    assert np.array_equal(observation, np.clip(expected, *_bounds(plain)).astype(np.float32))


def _bounds(env: DrivingEnv) -> tuple[np.ndarray, np.ndarray]:
    return env.observation_space.low, env.observation_space.high


def test_start_offsets_move_the_start_and_are_checked():
    env = TrackDrivingEnv(start_speed_mps=5.0)
    _, info = env.reset(seed=0, options={"start_offsets": {"lateral_m": 1.5, "speed_mps": 2.0}})
    assert info["lateral_m"] == pytest.approx(1.5) and info["speed_mps"] == pytest.approx(7.0)
    _, info = env.reset(seed=0)
    assert info["lateral_m"] == 0.0 and info["speed_mps"] == pytest.approx(5.0)
    with pytest.raises(ConfigError, match="'start_offsets' must map lateral_m, speed_mps"):
        env.reset(options={"start_offsets": {"sideways": 1.0}})


def test_a_wrong_action_is_one_line_before_any_noise_is_drawn():
    env = registry.build("simulator", {"name": "track_driving", "action_noise_std": {"steer": 0.1}})
    env.reset(seed=0)
    state = env.unwrapped.np_random.bit_generator.state
    with pytest.raises(MacrolabError, match=r"action must be 3 finite numbers"):
        env.step([0.0, 1.0])
    assert env.unwrapped.np_random.bit_generator.state == state


def test_a_simulator_with_a_fixed_start_refuses_start_noise_and_offsets():
    class GridStart(TrackDrivingEnv):
        fixed_start = "this car always starts on its grid"

    from macrolab.simulators.base import with_noise

    factory = with_noise(GridStart)
    with pytest.raises(ConfigError, match=r"simulator.start_noise_std: this car always starts "
                       r"on its grid; give \{\} \(no start noise\)"):  # fmt: skip
        factory(start_noise_std={"lateral_m": 0.5})
    env = factory(start_noise_std={"lateral_m": 0.0})
    env.reset(seed=0)
    with pytest.raises(MacrolabError, match="this car always starts on its grid"):
        env.reset(options={"start_offsets": {"lateral_m": 1.0}})
