"""``macrolab-torcs``: set TORCS up for macrolab, check it, say where it is.

    macrolab-torcs setup [--force] [--no-check]   # as root: packages, headers, robot, check drive
    macrolab-torcs check                          # the check drive only (any user)
    macrolab-torcs info                           # folders, tracks, robot
    macrolab-torcs serve [--port 3001] [--track e-track-5]   # an SCR server for any SCR client

Errors are one line (``error: ...``) and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from macrolab import INTERRUPTED_EXIT_CODE
from macrolab.errors import MacrolabError

from macrolab_torcs.installation import find_installation


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="macrolab-torcs", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    setup_parser = commands.add_parser("setup", help="install TORCS, its headers and the robot")
    setup_parser.add_argument("--force", action="store_true", help="rebuild the robot")
    setup_parser.add_argument("--no-check", action="store_true", help="skip the check drive")
    commands.add_parser("check", help="a short drive on E-Track 5 (TORCS and the robot work)")
    commands.add_parser("info", help="where TORCS and the robot are")
    serve_parser = commands.add_parser(
        "serve", help="run TORCS as an SCR server (lockstep) for an SCR client until it quits"
    )
    serve_parser.add_argument("--port", type=int, default=3001)
    serve_parser.add_argument("--track", default="e-track-5")
    serve_parser.add_argument("--car", default="car1-trb1")
    args = parser.parse_args(argv)
    try:
        if args.command == "setup":
            from macrolab_torcs.setup import setup

            setup(check=not args.no_check, force=args.force)
        elif args.command == "check":
            from macrolab_torcs.setup import check_drive

            check_drive(print)
        elif args.command == "serve":
            from macrolab_torcs.process import TorcsProcess

            with TorcsProcess(args.track, car=args.car) as torcs:
                torcs.start(scr_port=args.port)
                print(f"TORCS {args.track} ({args.car}) waits for an SCR client on UDP port "
                      f"{args.port} (pid {torcs.pid}); Ctrl-C ends it")  # fmt: skip
                assert torcs.process is not None
                torcs.process.wait()
        else:
            installation = find_installation()
            tracks = installation.tracks()
            print(f"torcs-bin: {installation.binary}")
            print(f"data:      {installation.data_dir}")
            print(f"robot:     {installation.robot_so}")
            print(f"tracks:    {len(tracks)} ({', '.join(sorted(set(tracks.values())))})")
    except MacrolabError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(INTERRUPTED_EXIT_CODE)


if __name__ == "__main__":
    main()
