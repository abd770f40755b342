"""macrolab: macro-actions learnt from demonstration (PbD) and executed by reinforcement learning.

An implementation of Sung & Cho, "A Method for Learning Macro-Actions for Virtual Characters
Using Programming by Demonstration and Reinforcement Learning", as a declarative experiment
framework: components live in registries (:mod:`macrolab.registry`), experiments are Hydra
configs (``conf/``), runs are tracked in MLflow.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:  # one version source: pyproject.toml's [project] version, as installed
    __version__ = version("macrolab")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"


#: gymnasium ids of the built-in simulators and their entry points (imported on ``make``).
GYMNASIUM_ENVS: dict[str, str] = {
    "macrolab/TrackDriving-v0": "macrolab.simulators.track_driving.env:TrackDrivingEnv",
    "macrolab/PymunkCar-v0": "macrolab.simulators.pymunk_car:PymunkCarEnv",
    "macrolab/HighwayRacetrack-v0": "macrolab.simulators.highway_racetrack:HighwayRacetrackEnv",
}


def _register_gymnasium_envs() -> None:
    """Make ``gymnasium.make("macrolab/TrackDriving-v0")`` (and the other ids of
    :data:`GYMNASIUM_ENVS`) work after ``import macrolab``.

    Only the ids are registered here; a simulator module is imported when its Env is made, so
    ``import macrolab`` does not pay for pymunk or highway-env.
    """
    import gymnasium

    for env_id, entry_point in GYMNASIUM_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


_register_gymnasium_envs()
