"""Every track TORCS ships imports, closes within 1 m and has TORCS's own length (0.1%).

The lengths in ``torcs_lengths.csv`` were measured with TORCS's own track loader
(``measure_torcs_lengths.py`` beside this file: TORCS 1.3.7's ``modules/track/track.so``,
``TrackBuildv1``, on Debian's torcs-data 1.3.7). The installed-track tests skip when TORCS's data
is absent and fail instead when ``MACROLAB_REQUIRE_TORCS=1`` (CI sets it where TORCS is set up).
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from macrolab.tracks import load_track
from macrolab.tracks.torcs_xml import _turn_pieces, torcs_track_files

HERE = Path(__file__).parent
TABLE = {row["track"]: row for row in csv.DictReader((HERE / "torcs_lengths.csv").open())}
#: the lengths a running TORCS reports through the macrolab_scr robot (measure_robot_lengths.py)
ROBOT = {row["track"]: row for row in csv.DictReader((HERE / "torcs_robot_lengths.csv").open())}
INSTALLED = torcs_track_files()
REQUIRED = os.environ.get("MACROLAB_REQUIRE_TORCS") == "1"


def _need_torcs() -> None:
    if INSTALLED:
        return
    if REQUIRED:
        pytest.fail("MACROLAB_REQUIRE_TORCS=1 but no TORCS track data was found")
    pytest.skip("TORCS's track data (Debian: torcs-data) is not installed")


def test_the_table_covers_torcs_38_tracks() -> None:
    counts = {c: sum(r["category"] == c for r in TABLE.values()) for c in ("road", "oval", "dirt")}
    assert counts == {"road": 21, "oval": 9, "dirt": 8}


def test_every_installed_track_is_in_the_table() -> None:
    _need_torcs()
    assert sorted(INSTALLED) == sorted(TABLE)


@pytest.mark.parametrize("name", sorted(TABLE))
def test_torcs_track_imports_closes_and_has_torcs_length(name: str) -> None:
    _need_torcs()
    track = load_track(name)  # an installed TORCS track by name; validate() checks closure
    gap_m, turn_rad = track.closure_error()
    assert gap_m < 1.0 and math.degrees(turn_rad) < 1.0
    reference = float(TABLE[name]["length_m"])
    assert abs(track.length_m - reference) / reference < 1e-3
    assert track.width_m == pytest.approx(float(TABLE[name]["width_m"]))


def test_lengths_against_torcs_itself_when_its_loader_is_installed() -> None:
    """Where TORCS's track module is installed, it measures three tracks live (one with
    spiral turns, one version-3 oval, the undeclared-entity e-track-4)."""
    _need_torcs()
    library = Path(os.environ.get("MACROLAB_TORCS_LIB", "/usr/lib/x86_64-linux-gnu/torcs"))
    if not (library / "modules" / "track" / "track.so").is_file():
        pytest.skip("TORCS's track module is not installed")
    for name in ("corkscrew", "e-track-5", "e-track-4"):
        out = subprocess.run(
            [sys.executable, str(HERE / "measure_torcs_lengths.py")],
            capture_output=True,
            text=True,
            check=False,
            timeout=120,
            env={**os.environ, "MACROLAB_TORCS_ONLY": name},
        )
        assert out.returncode == 0, out.stderr
        rows = list(csv.DictReader(out.stdout.splitlines()))
        assert [r["track"] for r in rows] == [name]
        torcs_length = float(rows[0]["length_m"])
        assert abs(load_track(name).length_m - torcs_length) / torcs_length < 1e-3


def test_the_robot_reports_the_same_lengths_for_all_38() -> None:
    """The game's own length (robot) and the track module's (ctypes) agree to the millimetre,
    with the same width and number of TORCS segments."""
    assert sorted(ROBOT) == sorted(TABLE)
    for name, row in ROBOT.items():
        assert float(row["robot_length_m"]) == pytest.approx(
            float(TABLE[name]["length_m"]), abs=1e-3
        ), name
        assert int(row["robot_segments"]) == int(TABLE[name]["torcs_segments"]), name
        assert float(row["robot_width_m"]) == float(TABLE[name]["width_m"]), name


@pytest.mark.parametrize("name", sorted(ROBOT))
def test_length_within_0_1_percent_of_what_the_robot_reports(name: str) -> None:
    _need_torcs()
    reported = float(ROBOT[name]["robot_length_m"])
    assert abs(load_track(name).length_m - reported) / reported < 1e-3


@pytest.mark.xdist_group("torcs")  # a torcs-bin of its own: see plugins/macrolab-torcs/tests
def test_length_against_a_running_torcs_when_it_is_set_up() -> None:
    """Live, one track (about 2 s): TORCS started with the robot reports e-track-4's length."""
    _need_torcs()
    pytest.importorskip("macrolab_torcs", reason="the macrolab-torcs plugin is not installed")
    from macrolab_torcs.installation import TorcsMissing, find_installation
    from macrolab_torcs.process import TorcsProcess

    try:
        installation = find_installation()
    except TorcsMissing as error:
        if REQUIRED:
            pytest.fail(f"MACROLAB_REQUIRE_TORCS=1 but {error}", pytrace=False)
        pytest.skip(f"TORCS is not set up: {error}")
    with TorcsProcess("e-track-4", installation=installation) as torcs:
        torcs.start()
        reported = torcs.track_info().length_m
    assert reported == pytest.approx(float(ROBOT["e-track-4"]["robot_length_m"]), abs=1e-3)
    assert abs(load_track("e-track-4").length_m - reported) / reported < 1e-3


def test_spiral_turns_kept_elevation_banking_and_side_widths() -> None:
    """corkscrew: its spirals laid in TORCS's steps; heights, banking, side widths kept."""
    _need_torcs()
    track = load_track("corkscrew")
    spiral = [s for s in track.segments if s.name.startswith("s6.")]
    assert len(spiral) > 10 and spiral[0].radius_m < spiral[-1].radius_m
    assert max(s.z_start_m for s in track.segments) > 10.0  # the corkscrew drops a lot
    assert any(abs(s.bank_start_rad) > 0.01 for s in track.segments)
    assert len({s.side_widths_m for s in track.segments}) > 5


@given(
    radius=st.floats(5.0, 500.0),
    ratio=st.floats(0.2, 5.0),
    arc=st.floats(0.05, 3.0),
    steps=st.integers(2, 200),
)
def test_variable_radius_pieces_follow_torcs(
    radius: float, ratio: float, arc: float, steps: int
) -> None:
    """TORCS's subdivision: equal lengths, radii evenly from start to end, arcs summing to arc."""
    end = radius * ratio
    if abs(end - radius) < 1e-9:
        return
    pieces = list(_turn_pieces("lft", radius, end, arc, (radius + end) / 2 * arc, steps))
    assert len(pieces) == steps
    assert pieces[0][0] == pytest.approx(radius) and pieces[-1][0] == pytest.approx(end)
    assert sum(p[1] for p in pieces) == pytest.approx(arc)
    assert max(p[2] for p in pieces) == pytest.approx(min(p[2] for p in pieces))
    for r, a, length in pieces:
        assert r * a == pytest.approx(length)
