"""The ``macrolab.plugins`` entry point: registers simulator ``torcs`` and ``macrolab/Torcs-v0``.

Importing the env needs no TORCS: the installation is looked up when an env is built, so
listing components works on a machine without TORCS.
"""

from __future__ import annotations

import gymnasium
from macrolab.registry import register

from macrolab_torcs.env import make_env

GYMNASIUM_ID = "macrolab/Torcs-v0"

register("simulator", "torcs")(make_env)

if GYMNASIUM_ID not in gymnasium.registry:
    gymnasium.register(id=GYMNASIUM_ID, entry_point="macrolab_torcs.env:make_env")
