"""Loading tracks: a built-in name, an installed TORCS track's name, or a ``.yaml`` / ``.xml`` path.

Above both readers (:mod:`macrolab.tracks.geometry` for YAML's pieces and
:mod:`macrolab.tracks.torcs_xml`), so that neither imports the other's loader: the imports of
``macrolab.tracks`` run one way, geometry < torcs_xml < loading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from macrolab.errors import DataFileError
from macrolab.tracks.geometry import (
    CLOSURE_TOLERANCE_M,
    CLOSURE_TOLERANCE_RAD,
    ORIENTATIONS,
    SEGMENT_TYPES,
    Section,
    Segment,
    Track,
    check_segment,
)
from macrolab.tracks.torcs_xml import read_torcs_xml, torcs_track_files

TRACK_PACKAGE = "macrolab.conf"
TRACK_FOLDER = "tracks"

_YAML_TRACK_KEYS = {
    "name",
    "description",
    "source",
    "width_m",
    "orientation",
    "closed",
    "closure_tolerance_m",
    "closure_tolerance_deg",
    "segments",
    "sections",
}
_YAML_SEGMENT_KEYS = {"name", "type", "length_m", "radius_m", "arc_deg", "arc_rad"}


def builtin_track_names() -> list[str]:
    """Names of the tracks shipped in ``conf/tracks/``."""
    folder = resources.files(TRACK_PACKAGE) / TRACK_FOLDER
    return sorted(p.name.rsplit(".", 1)[0] for p in folder.iterdir() if p.name.endswith(".yaml"))


def resolve_track_path(track: str | Path) -> Path:
    """A track name (built-in ``e_track_5``, or an installed TORCS track such as ``aalborg``) or a
    path to a ``.yaml`` / ``.xml`` file, as a path."""
    text = str(track)
    if text.endswith((".yaml", ".yml", ".xml")) or "/" in text or "\\" in text:
        path = Path(text).expanduser()
        if not path.is_file():
            raise DataFileError(path, "track file not found")
        return path
    candidate = resources.files(TRACK_PACKAGE) / TRACK_FOLDER / f"{text}.yaml"
    if not candidate.is_file():
        installed = torcs_track_files()
        if text in installed:
            return installed[text]
        known = ", ".join(builtin_track_names())
        torcs = (
            f"; or an installed TORCS track: {', '.join(sorted(installed))}"
            if installed
            else "; TORCS tracks by name once TORCS's data is installed"
        )
        raise DataFileError(
            text,
            f"unknown track; built-in tracks: {known} (or give a path to a .yaml/.xml file)"
            + torcs,
        )
    return Path(str(candidate))


def load_track(
    track: str | Path,
    *,
    closure_tolerance_m: float | None = None,
    closure_tolerance_deg: float | None = None,
) -> Track:
    """Load and validate a track by built-in name or from a YAML / TORCS XML file.

    The closure tolerances override the file's own (YAML ``closure_tolerance_m`` /
    ``closure_tolerance_deg``) and the defaults (1 m, 1 deg).
    """
    path = resolve_track_path(track)
    if path.suffix == ".xml":
        loaded, file_tolerances = read_torcs_xml(path), {}
    else:
        loaded, file_tolerances = _read_yaml_track(path)
    tol_m = (
        closure_tolerance_m
        if closure_tolerance_m is not None
        else file_tolerances.get("m", CLOSURE_TOLERANCE_M)
    )
    tol_deg = (
        closure_tolerance_deg
        if closure_tolerance_deg is not None
        else file_tolerances.get("deg", math.degrees(CLOSURE_TOLERANCE_RAD))
    )
    loaded.validate(closure_tolerance_m=tol_m, closure_tolerance_rad=math.radians(tol_deg))
    return loaded


def _read_yaml_track(path: Path) -> tuple[Track, dict[str, float]]:
    import yaml

    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise DataFileError(path, f"cannot read track file: {error}") from None
    except yaml.YAMLError as error:
        raise DataFileError(path, f"not valid YAML: {' '.join(str(error).split())}") from None
    if not isinstance(data, Mapping):
        raise DataFileError(path, "a track file must be a mapping with width_m and segments")
    track = track_from_mapping(data, source=str(path))
    tolerances = {}
    if "closure_tolerance_m" in data:
        tolerances["m"] = _number(path, "closure_tolerance_m", data["closure_tolerance_m"])
    if "closure_tolerance_deg" in data:
        tolerances["deg"] = _number(path, "closure_tolerance_deg", data["closure_tolerance_deg"])
    return track, tolerances


def track_from_mapping(data: Mapping[str, Any], *, source: str = "<memory>") -> Track:
    """Build a track from the YAML structure (see ``docs/simulators.md``), checking its keys."""
    for key in data:
        if key not in _YAML_TRACK_KEYS:
            raise DataFileError(
                source,
                f"unknown key {key!r}; expected one of: {', '.join(sorted(_YAML_TRACK_KEYS))}",
            )
    if "width_m" not in data:
        raise DataFileError(source, "missing key 'width_m' (track width in metres)")
    raw_segments = data.get("segments")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise DataFileError(source, "'segments' must be a non-empty list")
    segments = [_segment_from_mapping(source, i, raw) for i, raw in enumerate(raw_segments)]
    for segment in segments:
        check_segment(source, segment)
    closed = data.get("closed", True)
    if not isinstance(closed, bool):
        raise DataFileError(source, f"'closed' must be true or false, got {closed!r}")
    sections = {}
    raw_sections = data.get("sections") or {}
    if not isinstance(raw_sections, Mapping):
        raise DataFileError(source, "'sections' must map names to {start_m, end_m}")
    for name, raw in raw_sections.items():
        if not isinstance(raw, Mapping) or set(raw) != {"start_m", "end_m"}:
            raise DataFileError(source, f"section {name!r}: expected start_m and end_m")
        sections[str(name)] = Section(
            str(name),
            _number(source, f"sections.{name}.start_m", raw["start_m"]),
            _number(source, f"sections.{name}.end_m", raw["end_m"]),
        )
    track = Track(
        name=str(data.get("name", Path(source).stem)),
        width_m=_number(source, "width_m", data["width_m"]),
        segments=tuple(segments),
        closed=closed,
        sections=sections,
        source=source,
    )
    orientation = data.get("orientation")
    if orientation is not None:
        if orientation not in ORIENTATIONS:
            raise DataFileError(
                source, f"orientation must be one of {', '.join(ORIENTATIONS)}, got {orientation!r}"
            )
        if closed and orientation != track.orientation:
            raise DataFileError(
                source,
                f"orientation says {orientation} but the segments turn {track.orientation} "
                f"(net {math.degrees(track.total_turn_rad):.1f} deg)",
            )
    return track


def _segment_from_mapping(source: str, index: int, raw: Any) -> Segment:
    if not isinstance(raw, Mapping):
        raise DataFileError(source, f"segment #{index + 1}: expected a mapping, got {raw!r}")
    name = str(raw.get("name", f"#{index + 1}"))
    where = f"segment {name!r}"
    for key in raw:
        if key not in _YAML_SEGMENT_KEYS:
            raise DataFileError(
                source,
                f"{where}: unknown key {key!r}; expected one of: {', '.join(sorted(_YAML_SEGMENT_KEYS))}",
            )
    kind = raw.get("type")
    if kind not in SEGMENT_TYPES:
        raise DataFileError(
            source, f"{where}: unknown segment type {kind!r}; expected one of: str, lft, rgt"
        )
    if kind == "str":
        if "length_m" not in raw:
            raise DataFileError(source, f"{where}: a straight needs length_m")
        return Segment.straight(name, _number(source, f"{where}: length_m", raw["length_m"]))
    if "radius_m" not in raw or ("arc_deg" not in raw and "arc_rad" not in raw):
        raise DataFileError(source, f"{where}: an arc needs radius_m and arc_deg (or arc_rad)")
    if "arc_deg" in raw and "arc_rad" in raw:
        raise DataFileError(source, f"{where}: give arc_deg or arc_rad, not both")
    arc = (
        math.radians(_number(source, f"{where}: arc_deg", raw["arc_deg"]))
        if "arc_deg" in raw
        else _number(source, f"{where}: arc_rad", raw["arc_rad"])
    )
    return Segment.arc(name, kind, _number(source, f"{where}: radius_m", raw["radius_m"]), arc)


def _number(source: Any, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DataFileError(source, f"{where} must be a number, got {value!r}")
    return float(value)
