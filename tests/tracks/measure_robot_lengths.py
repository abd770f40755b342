"""Ask a running TORCS for each track's length: the macrolab_scr robot's ``(track k)`` answer.

    python tests/tracks/measure_robot_lengths.py > tests/tracks/torcs_robot_lengths.csv
    MACROLAB_TORCS_ONLY=e-track-4 python tests/tracks/measure_robot_lengths.py   # one track

A second check beside ``measure_torcs_lengths.py`` (which builds each track with TORCS's track
module through ctypes): this one starts the game itself (``torcs-bin``, the macrolab-torcs
plugin's ``TorcsProcess``) on the track, as a race does, and reads ``tTrack.length`` as the
robot reports it (``trackLength``, printed with 9 significant digits), with its width and the
number of TORCS's own segments. Needs ``macrolab-torcs setup`` (TORCS 1.3.7 and the robot).
One track takes a few seconds (TORCS loads it and sends the first state).
"""

from __future__ import annotations

import csv
import os
import sys

from macrolab_torcs.installation import find_installation
from macrolab_torcs.process import TorcsProcess

COLUMNS = ("category", "track", "robot_length_m", "robot_width_m", "robot_segments")


def main() -> None:
    """Print one CSV row per installed TORCS track (or the one ``MACROLAB_TORCS_ONLY`` names)."""
    installation = find_installation()
    tracks = installation.tracks()
    only = os.environ.get("MACROLAB_TORCS_ONLY")
    names = [only] if only else sorted(tracks, key=lambda n: (tracks[n], n))
    writer = csv.writer(sys.stdout, lineterminator="\n")
    writer.writerow(COLUMNS)
    for name in names:
        with TorcsProcess(name, installation=installation) as torcs:
            torcs.start()
            info = torcs.track_info()
        writer.writerow(
            (tracks[name], name, f"{info.length_m:.3f}", f"{info.width_m:g}", len(info.segments))
        )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
