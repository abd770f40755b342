"""macrolab: macro-actions learnt from demonstration (PbD) and executed by reinforcement learning.

An implementation of Sung & Cho, "A Method for Learning Macro-Actions for Virtual Characters
Using Programming by Demonstration and Reinforcement Learning", as a declarative experiment
framework: components live in registries (:mod:`macrolab.registry`), experiments are Hydra
configs (``conf/``), runs are tracked in MLflow.
"""

from __future__ import annotations

__version__ = "0.1.0"


def _register_gymnasium_envs() -> None:
    """Make ``gymnasium.make("macrolab/TrackDriving-v0")`` work after ``import macrolab``.

    Only the id is registered here; the simulator module is imported when the Env is made.
    """
    import gymnasium

    if "macrolab/TrackDriving-v0" not in gymnasium.registry:
        gymnasium.register(
            id="macrolab/TrackDriving-v0",
            entry_point="macrolab.simulators.track_driving.env:TrackDrivingEnv",
        )


_register_gymnasium_envs()
