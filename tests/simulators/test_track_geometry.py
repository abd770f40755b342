"""Track geometry: E-Track 5 as TORCS defines it, projection round trips, bad YAML tracks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab.errors import DataFileError
from macrolab.tracks import Segment, Track, builtin_track_names, load_track

E_TRACK_5 = load_track("e_track_5")


def test_e_track_5_is_torcs_e_track_5() -> None:
    assert E_TRACK_5.length_m == pytest.approx(1621.73, abs=0.005)
    gap_m, turn_rad = E_TRACK_5.closure_error()
    assert gap_m < 1e-6 and turn_rad < 1e-9
    assert E_TRACK_5.width_m == 20.0
    assert E_TRACK_5.orientation == "anticlockwise"
    assert E_TRACK_5.total_turn_rad == pytest.approx(2 * math.pi)
    names = [seg.name for seg in E_TRACK_5.segments]
    assert names[:3] == ["s1", "t1-1", "t1-2"] and names[-1] == "s3"
    assert E_TRACK_5.min_radius_m == 100.0
    assert "e_track_5" in builtin_track_names()


def test_reference_torcs_xml_gives_the_same_track() -> None:
    reference = Path("/work/shared/reference/torcs-tracks/e-track-5.xml")
    if not reference.is_file():
        pytest.skip("reference TORCS file not present on this machine")
    imported = load_track(reference)
    assert imported.length_m == pytest.approx(E_TRACK_5.length_m, abs=1e-9)
    assert [s.type for s in imported.segments] == [s.type for s in E_TRACK_5.segments]


def test_curvature_and_heading_along_e_track_5() -> None:
    assert E_TRACK_5.curvature_at(50.0) == 0.0
    assert E_TRACK_5.curvature_at(150.0) == pytest.approx(0.01)  # t1: left R100
    assert E_TRACK_5.curvature_at(400.0) == pytest.approx(-0.01)  # t2: right R100
    # mean curvature over all of t1 (132.5 deg over 231.26 m) is exactly 1/R
    t1_end = 100 + math.radians(132.5) * 100
    assert E_TRACK_5.mean_curvature(100.0, t1_end) == pytest.approx(0.01)
    # half of s1 then half of t1: half of 1/R
    assert E_TRACK_5.mean_curvature(50.0, 150.0) == pytest.approx(0.005)
    # the window wraps across the start line: s3 then s1 are straight
    assert E_TRACK_5.mean_curvature(1600.0, 1650.0) == pytest.approx(0.0, abs=1e-12)
    x, y, heading = E_TRACK_5.pose_at(t1_end)
    assert heading == pytest.approx(math.radians(132.5))


@settings(max_examples=300, deadline=None)
@given(
    s=st.floats(0.0, 1621.7, allow_nan=False),
    lateral=st.floats(-15.0, 15.0, allow_nan=False),
    heading_offset=st.floats(-3.0, 3.0, allow_nan=False),
)
def test_projection_round_trip(s: float, lateral: float, heading_offset: float) -> None:
    x, y, heading = E_TRACK_5.pose_at(s, lateral)
    where = E_TRACK_5.project(x, y, heading + heading_offset)
    assert where.s_m == pytest.approx(s, abs=1e-6) or abs(where.s_m - s) == pytest.approx(
        E_TRACK_5.length_m, abs=1e-6
    )
    assert where.lateral_m == pytest.approx(lateral, abs=1e-6)
    assert where.heading_error == pytest.approx(
        math.remainder(heading_offset, 2 * math.pi), abs=1e-6
    )


@settings(max_examples=200, deadline=None)
@given(
    s=st.floats(0.0, 1621.7, allow_nan=False),
    ds=st.floats(-2.0, 2.0, allow_nan=False),
    lateral=st.floats(-12.0, 12.0, allow_nan=False),
)
def test_hinted_projection_follows_a_moving_point(s: float, ds: float, lateral: float) -> None:
    """Projecting from the previous segment (as a car moves) gives the global answer."""
    previous = E_TRACK_5.project(*E_TRACK_5.pose_at(s, lateral)[:2])
    x, y, _ = E_TRACK_5.pose_at(s + ds, lateral)
    hinted = E_TRACK_5.project(x, y, hint=previous.segment)
    expected = (s + ds) % E_TRACK_5.length_m
    assert math.remainder(hinted.s_m - expected, E_TRACK_5.length_m) == pytest.approx(0, abs=1e-6)
    assert hinted.lateral_m == pytest.approx(lateral, abs=1e-6)


def test_sampled_edges_lie_at_half_width() -> None:
    left, right = E_TRACK_5.edges(step_m=5.0)
    assert np.allclose(left[0], left[-1]) and np.allclose(right[0], right[-1])
    for point in left[::17]:
        assert E_TRACK_5.project(*point).lateral_m == pytest.approx(10.0, abs=1e-6)
    for point in right[::17]:
        assert E_TRACK_5.project(*point).lateral_m == pytest.approx(-10.0, abs=1e-6)
    centre = E_TRACK_5.sample(step_m=1.0)
    steps = np.hypot(*np.diff(centre[:, :2], axis=0).T)
    assert steps.sum() == pytest.approx(E_TRACK_5.length_m, rel=1e-4)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


GOOD_SQUARE = """
width_m: 10
segments:
  - {name: a, type: str, length_m: 100}
  - {name: b, type: lft, radius_m: 20, arc_deg: 90}
  - {name: c, type: str, length_m: 100}
  - {name: d, type: lft, radius_m: 20, arc_deg: 90}
  - {name: e, type: str, length_m: 100}
  - {name: f, type: lft, radius_m: 20, arc_deg: 90}
  - {name: g, type: str, length_m: 100}
  - {name: h, type: lft, radius_m: 20, arc_deg: 90}
"""


def test_a_hand_written_yaml_track_loads(tmp_path: Path) -> None:
    track = load_track(_write(tmp_path, GOOD_SQUARE))
    assert track.length_m == pytest.approx(400 + 2 * math.pi * 20)
    assert track.orientation == "anticlockwise"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("length_m: 100}\n  - {name: b", "length_m: 90}\n  - {name: b"),
            r"bad.yaml: track does not close: the end of the last segment 'h' is 10\.000 m",
        ),
        (
            ("{name: b, type: lft, radius_m: 20", "{name: b, type: lft, radius_m: -20"),
            r"bad.yaml: segment 'b': radius must be > 0 m, got -20",
        ),
        (
            ("{name: a, type: str, length_m: 100}", "{name: a, type: str, length_m: -100}"),
            r"bad.yaml: segment 'a': length must be > 0 m, got -100",
        ),
        (
            ("{name: c, type: str", "{name: c, type: hairpin"),
            r"bad.yaml: segment 'c': unknown segment type 'hairpin'; expected one of: str, lft, rgt",
        ),
        (
            ("width_m: 10", "width_m: 10\nsections: {late: {start_m: 100, end_m: 700}}"),
            r"bad.yaml: section 'late': end_m 700.0 m is past the end of the track \(0..525.66 m\)",
        ),
        (
            ("width_m: 10", "width_m: 10\norientation: clockwise"),
            r"orientation says clockwise but the segments turn anticlockwise",
        ),
        (
            (
                "{name: d, type: lft, radius_m: 20, arc_deg: 90}",
                "{name: d, type: lft, radius_m: 20}",
            ),
            r"segment 'd': an arc needs radius_m and arc_deg",
        ),
        (("width_m: 10", "width_m: 10\nlenght: 3"), r"unknown key 'lenght'"),
    ],
)
def test_bad_tracks_get_one_line_naming_file_and_segment(
    tmp_path: Path, edit: tuple[str, str], message: str
) -> None:
    text = GOOD_SQUARE.replace(*edit, 1)
    assert text != GOOD_SQUARE
    with pytest.raises(DataFileError, match=message) as caught:
        load_track(_write(tmp_path, text))
    assert "\n" not in str(caught.value)


def test_closure_tolerance_is_configurable(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        GOOD_SQUARE.replace("length_m: 100}\n  - {name: b", "length_m: 99.5}\n  - {name: b", 1),
    )
    with pytest.raises(DataFileError, match="does not close"):
        load_track(path, closure_tolerance_m=0.1)
    assert load_track(path).closure_error()[0] == pytest.approx(0.5)


def test_unknown_track_name_lists_builtins() -> None:
    with pytest.raises(DataFileError, match="unknown track; built-in tracks: .*e_track_5"):
        load_track("e_track_55")


def test_open_track_sections_and_projection_clamp() -> None:
    track = Track(
        "line",
        8.0,
        (Segment.straight("a", 50), Segment.arc("b", "rgt", 30, math.pi / 2)),
        closed=False,
    )
    track.validate()
    assert track.check_section(10, 40) == 30
    with pytest.raises(DataFileError, match="must be after start_m"):
        track.check_section(40, 10)
    assert E_TRACK_5.check_section(1600, 21.73) == pytest.approx(43.46, abs=0.01)
    where = track.project(-5.0, 1.0)
    assert where.s_m == 0.0 and where.lateral_m == pytest.approx(1.0)


@st.composite
def open_tracks(draw) -> Track:
    """Random open chains of straights and arcs (they may cross themselves)."""
    pieces = []
    for i in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["str", "lft", "rgt"]))
        if kind == "str":
            pieces.append(Segment.straight(f"p{i}", draw(st.floats(1.0, 300.0))))
        else:
            radius = draw(st.floats(30.0, 400.0))
            pieces.append(Segment.arc(f"p{i}", kind, radius, draw(st.floats(0.05, 3.0))))
    return Track("random", 20.0, tuple(pieces), closed=False)


@settings(max_examples=150, deadline=None)
@given(track=open_tracks(), where=st.floats(0.0, 1.0), lateral=st.floats(-9.9, 9.9))
def test_projection_round_trip_on_random_tracks(track: Track, where: float, lateral: float) -> None:
    """From the piece a moving car was last on, projection recovers (s, lateral) exactly."""
    track.validate()
    s = where * track.length_m
    x, y, heading = track.pose_at(s, lateral)
    hint = track.segments.index(track.segment_at(max(s - 1.0, 0.0)))
    found = track.project(x, y, heading, hint=hint)
    assert found.s_m == pytest.approx(s, abs=1e-6)
    assert found.lateral_m == pytest.approx(lateral, abs=1e-6)
    assert found.heading_error == pytest.approx(0.0, abs=1e-6)


def test_track_inspection_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from macrolab.tracks.__main__ import main

    png = tmp_path / "map.png"
    main(["e_track_5", "--png", str(png), "--size", "200"])
    out = capsys.readouterr().out
    assert "length 1621.73 m, width 20 m, anticlockwise, closed" in out
    assert "t2-1         rgt     331.26" in out
    assert png.stat().st_size > 1000
    with pytest.raises(SystemExit) as stopped:
        main([str(tmp_path / "missing.yaml")])
    assert stopped.value.code == 2
    assert (
        capsys.readouterr().err.strip()
        == f"error: {tmp_path / 'missing.yaml'}: track file not found"
    )
