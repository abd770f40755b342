"""The built-in simulators are gymnasium ids: ``gymnasium.make`` builds them and they pass
gymnasium's checker in every declared render mode."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import macrolab

ENV_CLASSES = {
    "macrolab/TrackDriving-v0": "TrackDrivingEnv",
    "macrolab/PymunkCar-v0": "PymunkCarEnv",
    "macrolab/HighwayRacetrack-v0": "HighwayRacetrackEnv",
}


def test_every_builtin_simulator_has_an_id() -> None:
    assert set(macrolab.GYMNASIUM_ENVS) == set(ENV_CLASSES)
    for env_id in ENV_CLASSES:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", list(ENV_CLASSES))
def test_gymnasium_make_builds_the_simulator_and_check_env_passes(env_id: str) -> None:
    # The spec keeps the make() kwargs, so check_env's own makes (one per render mode:
    # rgb_array and human, headless under SDL_VIDEODRIVER=dummy) draw small frames too.
    env = gym.make(env_id, render_mode="rgb_array", render_size_px=96, max_time_s=5.0)
    try:
        assert type(env.unwrapped).__name__ == ENV_CLASSES[env_id]
        assert env.unwrapped.spec is not None and env.unwrapped.spec.id == env_id
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=False)
        # gymnasium's checker says what it doubts with logger.warn. pymunk and highway-env
        # leave the unbounded features (progress, lateral offset, ...) at +-inf, by design.
        complaints = [
            str(w.message)
            for w in caught
            if "WARN" in str(w.message) and "infinity" not in str(w.message)
        ]
        assert complaints == []
        # Through gymnasium's wrappers (order enforcing, passive checker) as users get it.
        observation, info = env.reset(seed=1)
        assert env.observation_space.contains(observation)
        for _ in range(5):  # full throttle from rest, straight ahead
            observation, reward, terminated, truncated, info = env.step(
                np.array([0.0, 1.0, 0.0], np.float32)
            )
            assert env.observation_space.contains(observation)
            assert reward >= 0 and not terminated and not truncated
        assert info["progress_m"] > 0 and info["speed_mps"] > 0
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        env.close()


def test_registration_imports_no_simulator() -> None:
    code = (
        "import sys, gymnasium, macrolab; "
        "assert 'macrolab/PymunkCar-v0' in gymnasium.registry; "
        "print(sorted(m for m in ('pymunk', 'highway_env', 'numba') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"
