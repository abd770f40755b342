"""The built-in simulator: a bicycle-model car on a TORCS track (``simulator=track_driving``).

* :class:`~macrolab.simulators.track_driving.env.TrackDrivingEnv`: the gymnasium Env, also
  registered as ``macrolab/TrackDriving-v0``;
* :mod:`~macrolab.simulators.track_driving.compiled`: the same physics as numba functions over
  arrays, for compiled training loops;
* :mod:`~macrolab.simulators.track_driving.car`: the car's parameters and their defaults.
"""

from macrolab.registry import register
from macrolab.simulators.track_driving.car import CarParameters
from macrolab.simulators.track_driving.compiled import FEATURE_NAMES, feature_names
from macrolab.simulators.track_driving.env import TrackDrivingEnv, make_env

register("simulator", "track_driving")(make_env)

__all__ = ["FEATURE_NAMES", "CarParameters", "TrackDrivingEnv", "feature_names"]
