"""Sections in track terms: corners, the computed default, E-Track 5's own, the 390 m warning."""

from __future__ import annotations

import logging
import math

import pytest

from macrolab.simulators.common import track_section
from macrolab.tracks import DEFAULT_SECTION, Segment, Track, load_track


def _s_bend_track() -> Track:
    """A 10 m wide open stretch with an R30 S-bend (the issue's example) and two hairpins."""
    segments = [
        Segment.straight("s1", 120.0),
        Segment.arc("r1", "rgt", 30.0, math.pi / 2),
        Segment.arc("l1", "lft", 30.0, math.pi / 2),
        Segment.straight("s2", 80.0),
        Segment.arc("r2", "rgt", 60.0, math.pi),
        Segment.straight("s3", 200.0),
        Segment.arc("r3", "rgt", 50.0, math.pi),
    ]
    return Track("S-bend", 10.0, tuple(segments), closed=False)


def test_e_track_5_corners_and_its_own_default_section() -> None:
    track = load_track("e_track_5")
    corners = track.corners()
    assert [c.direction for c in corners] == ["lft", "rgt", "lft", "lft", "rgt", "lft"]
    assert corners[0].start_m == pytest.approx(100.0)
    assert corners[0].end_m == pytest.approx(100.0 + 100.0 * math.radians(132.5))
    assert track.section(DEFAULT_SECTION).end_m == 390.0  # its file's, not the computed one
    assert track_section(track, DEFAULT_SECTION, 0.0, None, 1) == (0.0, 390.0, 390.0)


def test_computed_default_ends_past_the_first_corner() -> None:
    track = _s_bend_track()
    corners = track.corners()
    assert [c.direction for c in corners][:2] == ["rgt", "lft"]  # an S-bend is two corners
    default = track.section(DEFAULT_SECTION)
    assert default.start_m == 0.0
    assert default.end_m == pytest.approx(corners[0].end_m + 60.0)
    two = track.default_section(corners=2)
    assert two.end_m == pytest.approx(corners[1].end_m + 60.0)


def test_explicit_end_wins_over_the_default() -> None:
    track = load_track("e_track_5")
    assert track_section(track, DEFAULT_SECTION, 0.0, 500.0, 1) == (0.0, 500.0, 500.0)


def test_e_track_5_end_on_another_track_is_warned_in_one_line(
    caplog: pytest.LogCaptureFixture,
) -> None:
    track = _s_bend_track()
    with caplog.at_level(logging.WARNING):
        track_section(track, None, 0.0, 390.0, 1)
    (record,) = [r for r in caplog.records if "E-Track 5" in r.getMessage()]
    message = record.getMessage()
    assert "\n" not in message and "simulator.section=default" in message
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        track_section(load_track("e_track_5"), None, 0.0, 390.0, 1)
    assert not caplog.records
