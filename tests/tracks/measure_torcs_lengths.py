"""Measure every installed TORCS track's length with TORCS's own track loader.

    python tests/tracks/measure_torcs_lengths.py > tests/tracks/torcs_lengths.csv

Loads TORCS 1.3's track module (``modules/track/track.so``, the code the game and ``trackgen``
use to build a track) with ctypes and calls its ``TrackBuildv1`` on each track file, then reads
``tTrack.length`` (the sum of the lengths of the segments it laid; float32), ``nseg``,
``version`` and ``width``. Each track is built in a fresh process (the module keeps global state).

TORCS's expat refuses ``data/tracks/objects.xml`` as shipped by Debian (it declares UTF-8 but
has a Latin-1 byte in a comment), so the files are copied into a temporary tree first, with the
non-UTF-8 files of ``data/tracks/`` transcoded; geometry is not in those files.
Needs Linux with TORCS installed (Debian's torcs, torcs-data); ``MACROLAB_TORCS_DIR`` and
``MACROLAB_TORCS_LIB`` override the data and library folders; ``MACROLAB_TORCS_ONLY=<name>``
measures one track.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DATA = Path(os.environ.get("MACROLAB_TORCS_DIR", "/usr/share/games/torcs"))
LIB = Path(os.environ.get("MACROLAB_TORCS_LIB", "/usr/lib/x86_64-linux-gnu/torcs"))


def build(track_file: str) -> str:
    """In this process: TORCS's length, segment count, version and width of one track."""
    ctypes.CDLL("libexpat.so.1", mode=ctypes.RTLD_GLOBAL)
    for name in ("libtxml.so", "libtgf.so", "librobottools.so"):
        ctypes.CDLL(str(LIB / "lib" / name), mode=ctypes.RTLD_GLOBAL)
    module = ctypes.CDLL(str(LIB / "modules" / "track" / "track.so"), mode=ctypes.RTLD_GLOBAL)
    track_build = module._Z12TrackBuildv1Pc  # tTrack *TrackBuildv1(char *trackfile)
    track_build.restype = ctypes.c_void_p
    track_build.argtypes = [ctypes.c_char_p]
    track = track_build(track_file.encode())
    if not track:
        raise SystemExit(f"TORCS could not build {track_file}")
    # struct Track { const char *name, *author; char *filename; void *params;
    #                char *internalname; const char *category; int nseg, version;
    #                tdble length, width; ... }   (TORCS 1.3 interfaces/track.h)
    nseg = ctypes.c_int.from_address(track + 48).value
    version = ctypes.c_int.from_address(track + 52).value
    length = ctypes.c_float.from_address(track + 56).value
    width = ctypes.c_float.from_address(track + 60).value
    return f"{length:.3f},{nseg},{version},{width:g}"


def main() -> None:
    """Print ``category,track,length_m,torcs_segments,version,width_m`` for every track."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "data" / "tracks").mkdir(parents=True)
        for source in sorted((DATA / "data" / "tracks").glob("*.xml")):
            raw = source.read_bytes()
            try:
                raw.decode("utf-8")
            except UnicodeDecodeError:
                raw = raw.decode("latin-1").encode("utf-8")
            (root / "data" / "tracks" / source.name).write_bytes(raw)
        print("category,track,length_m,torcs_segments,version,width_m")
        only = os.environ.get("MACROLAB_TORCS_ONLY")
        for source in sorted(DATA.glob("tracks/*/*/*.xml")):
            if source.stem != source.parent.name or (only and source.stem != only):
                continue
            relative = source.relative_to(DATA)
            (root / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, root / relative)
            out = (
                subprocess.run(
                    [sys.executable, __file__, "--build", str(relative)],
                    cwd=root,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                .stdout.strip()
                .splitlines()[-1]
            )
            print(f"{relative.parts[1]},{relative.parts[2]},{out}")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--build":
        print(build(sys.argv[2]))
    else:
        main()
