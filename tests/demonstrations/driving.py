"""Drive one race of the scripted driver to its end (the demonstration tests' shared loop)."""

from __future__ import annotations

import numpy as np

from macrolab.demonstrations.demonstrators import race_seed
from macrolab.demonstrations.scripted import DriverProfile, ScriptedDriver


def drive_race(env, race: int, profile: DriverProfile) -> tuple[ScriptedDriver, dict]:
    """Race ``race`` of demo seed 0 (its first attempt) on ``env``: the driver and the last info."""
    seed = race_seed(0, race, 0)
    driver = ScriptedDriver(env, profile, np.random.default_rng(seed))
    _, info = env.reset(seed=seed % (2**31))
    driver.reset(info)
    for _ in range(200_000):
        _, _, terminated, truncated, info = env.step(driver.act())
        driver.observe(info)
        if terminated or truncated:
            break
    return driver, info
