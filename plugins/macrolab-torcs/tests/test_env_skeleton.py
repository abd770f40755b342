"""The torcs env on macrolab's simulator skeleton: the shared checks, the noise keys of the
registered factory, and noise through the wrappers on a real TORCS (a few seconds of it)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from macrolab import registry
from macrolab.errors import ConfigError, MacrolabError
from macrolab.simulators.base import DrivingEnv
from macrolab.simulators.noise import NOISE_KEYS, ActionNoise, ObservationNoise, noise_wrappers

from macrolab_torcs.env import TorcsEnv, make_env
from macrolab_torcs.leaks import torcs_pids


def test_the_registered_factory_is_the_skeleton_s_with_the_noise_keys():
    component = registry.get("simulator", "torcs")
    assert component.factory is make_env and component.provider == "macrolab-torcs"
    assert issubclass(TorcsEnv, DrivingEnv) and make_env.simulator_class is TorcsEnv
    parameters = inspect.signature(make_env).parameters
    assert set(NOISE_KEYS) <= set(parameters)
    assert {"torcs_track", "torcs_car", "installation"} <= set(parameters)
    assert set(NOISE_KEYS).isdisjoint(inspect.signature(TorcsEnv).parameters)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"lookahead_m": [50.0, 25.0]}, "simulator.lookahead_m must be increasing"),
        ({"max_time_s": -1.0}, "simulator.max_time_s must be > 0"),
        ({"action_noise_std": {"wheel": 0.1}}, "simulator.action_noise_std: unknown name"),
        ({"start_noise_std": {"heading_rad": 0.1}}, "on TORCS's grid; give {} (no start noise)"),
    ],
)
def test_the_shared_checks_are_one_line_before_torcs_is_looked_up(config, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_env(**config)


def test_a_start_offset_is_refused_before_torcs_starts(torcs_installation):
    env = TorcsEnv(installation=torcs_installation)
    with pytest.raises(MacrolabError, match="the torcs simulator starts every episode on"):
        env.reset(seed=0, options={"start_offsets": {"lateral_m": 1.0}})
    assert env.torcs is None  # nothing was started


def test_noise_comes_from_the_wrappers_and_is_fixed_by_the_seed(torcs_installation):
    env = make_env(
        action_noise_std={"steer": 0.05},
        observation_noise_std={"speed_mps": 0.1},
        installation=torcs_installation,
    )
    assert isinstance(env, ObservationNoise) and isinstance(env.env, ActionNoise)
    assert noise_wrappers(env) == ["action_noise_std", "observation_noise_std"]

    def drive() -> tuple[np.ndarray, float]:
        observation, _ = env.reset(seed=4)
        rows = [observation]
        for _ in range(40):
            observation, _, _, _, info = env.step([0.0, 1.0, 0.0])
            rows.append(observation)
        return np.array(rows), info["torcs_x"]

    try:
        first, first_x = drive()
        second, second_x = drive()
        pid = env.unwrapped.torcs.pid
    finally:
        env.close()
    assert np.array_equal(first, second) and first_x == second_x
    assert pid not in torcs_pids()
