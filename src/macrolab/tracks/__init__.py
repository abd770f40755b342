"""Tracks in TORCS's vocabulary: geometry, projection onto the track, YAML and TORCS XML files.

``load_track("e_track_5")`` loads a built-in track from ``conf/tracks/``; a path to a ``.yaml``
or TORCS ``.xml`` file loads that. The compiled kernels over the same geometry are in
:mod:`macrolab.tracks.kernels`.
"""

from macrolab.tracks.geometry import (
    DEFAULT_SECTION,
    Corner,
    Section,
    Segment,
    Track,
    TrackPosition,
)
from macrolab.tracks.loading import builtin_track_names, load_track, track_from_mapping

__all__ = [
    "DEFAULT_SECTION",
    "Corner",
    "Section",
    "Segment",
    "Track",
    "TrackPosition",
    "builtin_track_names",
    "load_track",
    "track_from_mapping",
]
