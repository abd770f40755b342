"""TORCS XML import: entities in the DOCTYPE, units, multi-part and spiral turns, bad files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from macrolab.errors import DataFileError
from macrolab.tracks import load_track
from macrolab.tracks.torcs_xml import read_torcs_xml

FIXTURES = Path(__file__).parent / "fixtures"


def test_stadium_with_entities_and_mixed_units() -> None:
    track = load_track(FIXTURES / "stadium_units.xml")
    assert track.name == "Stadium"
    assert track.width_m == pytest.approx(12.0, abs=1e-6)  # 39.37 ft
    assert len(track.segments) == 7  # multi-part turns stay as their parts
    assert track.length_m == pytest.approx(200 + 2 * math.pi * 50, abs=1e-6)
    assert track.closure_error()[0] < 1e-6
    assert [round(s.radius_m, 6) for s in track.segments[1:4]] == [50.0, 50.0, 50.0]  # m, cm, none
    assert track.segments[3].arc_rad == pytest.approx(math.pi / 3)  # no unit = radians (SI)


def test_spiral_turn_is_laid_in_steps() -> None:
    track = read_torcs_xml(FIXTURES / "spiral_turn.xml")
    """TORCS (track4.cpp): equal-length steps, radii 40 .. 80 evenly, arcs adding up to 90 deg."""
    pieces = track.segments[1:]
    assert [s.radius_m for s in pieces] == pytest.approx([40.0, 160 / 3, 200 / 3, 80.0])
    assert sum(s.arc_rad for s in pieces) == pytest.approx(math.pi / 2)
    assert len({round(s.length_m, 9) for s in pieces}) == 1
    step = math.pi / 2 / sum(1 / r for r in (40.0, 160 / 3, 200 / 3, 80.0))
    assert track.length_m == pytest.approx(50 + 4 * step)


TEMPLATE = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params SYSTEM "params.dtd" [
<!ENTITY default-surfaces SYSTEM "data/tracks/surfaces.xml">
]>
<params name="t">
  <section name="Surfaces">&default-surfaces;</section>
  <section name="Main Track">
    <attnum name="width" unit="m" val="10"/>
    <section name="segments">
      <section name="s1"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t1"><attstr name="type" val="lft"/><attnum name="radius" unit="m" val="@RADIUS@"/><attnum name="arc" unit="deg" val="180"/></section>
      <section name="s2"><attstr name="type" val="str"/><attnum name="lg" unit="m" val="100"/></section>
      <section name="t2"><attstr name="type" val="@TYPE@"/><attnum name="radius" unit="@UNIT@" val="30"/><attnum name="arc" unit="deg" val="@ARC@"/></section>
    </section>
  </section>
</params>
"""


def _xml(tmp_path: Path, **replace: str) -> Path:
    values = {"RADIUS": "30", "TYPE": "lft", "UNIT": "m", "ARC": "180"} | replace
    text = TEMPLATE
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    path = tmp_path / "track.xml"
    path.write_text(text)
    return path


def test_minimal_file_with_unresolved_external_entity_loads(tmp_path: Path) -> None:
    track = load_track(_xml(tmp_path))
    assert track.length_m == pytest.approx(200 + 2 * math.pi * 30)


@pytest.mark.parametrize(
    ("replace", "message"),
    [
        ({"ARC": "170"}, r"track.xml: track does not close: the end of the last segment 't2'"),
        ({"RADIUS": "-30"}, r"track.xml: segment 't1': radius must be > 0 m, got -30"),
        ({"TYPE": "curve"}, r"track.xml: segment 't2': unknown segment type 'curve'"),
        (
            {"UNIT": "furlong"},
            r"track.xml: segment 't2': radius has unit 'furlong'; known units: m",
        ),
        ({"RADIUS": "abc"}, r"track.xml: segment 't1': radius must be a number, got 'abc'"),
    ],
)
def test_bad_xml_tracks(tmp_path: Path, replace: dict[str, str], message: str) -> None:
    with pytest.raises(DataFileError, match=message):
        load_track(_xml(tmp_path, **replace))


def test_not_a_track_file(tmp_path: Path) -> None:
    path = tmp_path / "car.xml"
    path.write_text('<params name="car"><section name="Engine"/></params>')
    with pytest.raises(DataFileError, match='car.xml: no <section name="Main Track">'):
        load_track(path)
    path.write_text("<params><section")
    with pytest.raises(DataFileError, match="car.xml: not valid XML"):
        load_track(path)


def test_speed_dreams_track_segments_section(tmp_path: Path) -> None:
    """Speed Dreams names the list "Track Segments" rather than TORCS's "segments"."""
    path = _xml(tmp_path)
    path.write_text(path.read_text().replace('name="segments"', 'name="Track Segments"'))
    assert load_track(path).length_m == pytest.approx(200 + 2 * math.pi * 30)
