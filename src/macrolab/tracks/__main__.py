"""Check and inspect a track: ``python -m macrolab.tracks e_track_5``, an installed TORCS track
by name (``aalborg``) or a .yaml / TORCS .xml file.

Prints the track's length, width, orientation, closure and segments (one line each, with the
height and banking at each piece's start); with
``--png out.png`` also draws its map (the default section's ends marked). A bad track file gets one line naming file and segment.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from macrolab.errors import exit_on_user_error
from macrolab.tracks.geometry import DEFAULT_SECTION
from macrolab.tracks.loading import load_track


def main(argv: list[str] | None = None) -> None:
    """Entry point: print the track; a closed pipe (``| head``) ends it quietly."""
    try:
        _main(argv)
        sys.stdout.flush()
    except BrokenPipeError:
        # the reader went away: no traceback, and none at exit when Python flushes stdout
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        raise SystemExit(141) from None  # 128 + SIGPIPE, as other Unix tools


@exit_on_user_error
def _main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m macrolab.tracks", description=__doc__)
    parser.add_argument("track", help="built-in track name or path to a .yaml / .xml file")
    parser.add_argument("--png", help="write the track map to this PNG file")
    parser.add_argument("--size", type=int, default=600, help="PNG side in pixels")
    args = parser.parse_args(argv)

    track = load_track(args.track)
    gap_m, turn_rad = track.closure_error()
    print(f"{track.name}  ({track.source})")
    print(
        f"  length {track.length_m:.2f} m, width {track.width_m:g} m, {track.orientation}, "
        f"{'closed' if track.closed else 'open'}; closure gap {gap_m:.3g} m, "
        f"{math.degrees(turn_rad):.3g} deg"
    )
    print(
        f"  {'segment':<12} {'type':<4} {'start m':>9} {'length m':>9} {'radius m':>9} "
        f"{'arc deg':>8} {'z m':>7} {'bank deg':>8}"
    )
    s = 0.0
    for seg in track.segments:
        radius = f"{seg.radius_m:9.2f}" if seg.type != "str" else f"{'':>9}"
        arc = f"{math.degrees(seg.arc_rad):8.2f}" if seg.type != "str" else f"{'':>8}"
        print(
            f"  {seg.name:<12} {seg.type:<4} {s:9.2f} {seg.length_m:9.2f} {radius} {arc} "
            f"{seg.z_start_m:7.2f} {math.degrees(seg.bank_start_rad):8.2f}"
        )
        s += seg.length_m
    for section in track.sections.values():
        print(f"  section {section.name}: {section.start_m:g} m -> {section.end_m:g} m")
    if DEFAULT_SECTION not in track.sections:
        default = track.section(DEFAULT_SECTION)
        print(
            f"  section {DEFAULT_SECTION} (computed: start line through the first corner + 60 m): "
            f"{default.start_m:g} m -> {default.end_m:.1f} m"
        )
    if args.png:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import pygame

        from macrolab.simulators.rendering import TrackRenderer

        default = track.section(DEFAULT_SECTION)  # marked on the map
        renderer = TrackRenderer(track, args.size, section_marks_m=[default.start_m, default.end_m])
        x, y, heading = track.pose_at(0.0)
        frame = renderer.draw(x, y, heading, [], track.name)
        pygame.image.save(frame, args.png)
        print(f"  map written to {args.png}")


if __name__ == "__main__":
    main(sys.argv[1:])
