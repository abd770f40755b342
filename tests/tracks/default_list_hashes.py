"""SHA-256 of the default-list demonstrations of ``experiment=tracks`` (the driver's guard).

    python tests/tracks/default_list_hashes.py [track ...]        # print the hashes
    python tests/tracks/default_list_hashes.py --check            # compare with PINNED, exit 1

Each track's demonstration is recorded as ``macrolab experiment=tracks`` records it (the composed
config with ``experiment=tracks simulator.track=<track>``: demo seed 0, 10 races x 2 laps, an
attempt that leaves the track driven again) into a temporary folder, and its ``primitives.csv``
hashed. ``PINNED`` holds the hashes recorded on main 2d82d05, before issue 16's driver fixes for
the tracks outside that list (the same as the cached copies a ``macrolab experiment=tracks`` run
of main had recorded): a driver change that moves one of them changes a demonstration the
comparison was run on, and must say so. About 1 min a track here (4.3 min for the four at load
6 to 9), so it is a script and not a test; E-Track 5's is a test
(tests/demonstrations/test_default_demonstration.py).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_module

from macrolab.demonstrations.collect import collect_demonstrations

#: primitives.csv SHA-256 per track, recorded on main 2d82d05 with this script
PINNED = {
    "g-track-2": "7df38280cf4f15c611544a3088fe784c578489d0b92015643fb8b2a503fbf047",
    "corkscrew": "e815c279027987f34568b916d5f58acf91920cd4c9ce81b8f1a47872e491cffd",
    "alpine-2": "266c2d997254a80de844510621a055ef9206c775d3061d2d0d2de376c13e8bf5",
    "g-track-1": "f7a2924141cbaf7af3f87403c817e6b4b1509bbd01ed129504c9426b12bda378",
}


def demonstration_sha256(track: str) -> str:
    """The SHA-256 of ``primitives.csv`` of ``experiment=tracks``' demonstration of ``track``."""
    overrides = ["experiment=tracks", f"simulator.track={track}"]
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    with tempfile.TemporaryDirectory() as folder:
        collect_demonstrations(
            cfg.simulator, cfg.demonstrator, cfg.segmentation, cfg.demo_seed, folder, progress=False
        )
        return hashlib.sha256((Path(folder) / "primitives.csv").read_bytes()).hexdigest()


def main() -> int:
    """Print one line per track; with ``--check``, exit 1 if one differs from ``PINNED``."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("tracks", nargs="*", help="tracks (default: the four of PINNED)")
    parser.add_argument("--check", action="store_true", help="compare with PINNED")
    args = parser.parse_args()
    changed = []
    for track in args.tracks or list(PINNED):
        start = time.perf_counter()
        digest = demonstration_sha256(track)
        same = digest == PINNED.get(track)
        changed += [] if same else [track]
        print(
            f"{track:12s} {digest}  {'same' if same else 'DIFFERENT'} "
            f"({time.perf_counter() - start:.0f} s, load {os.getloadavg()[0]:.1f})",
            flush=True,
        )
    if args.check and changed:
        print(f"changed: {', '.join(changed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
