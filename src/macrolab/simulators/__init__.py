"""Simulators (registry ``simulator``): one module per simulator, all behind one interface.

Importing this package registers the built-in simulators.
"""

from macrolab.simulators import highway_racetrack, pymunk_car, track_driving  # noqa: F401
