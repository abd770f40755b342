"""Import TORCS / Speed Dreams track XML files (``<params>`` track descriptions).

What is read: the ``Main Track`` section's ``width`` and its ``segments`` (TORCS) or ``Track
Segments`` (Speed Dreams) list; per segment ``type`` (``str`` / ``lft`` / ``rgt``), ``lg`` for
straights, ``radius``, ``end radius``, ``arc`` and ``steps`` for turns, each converted from its
``unit`` attribute. Elevation, banking, surfaces, pits and sides are ignored (flat track).

TORCS semantics kept on purpose:

* a value without ``unit`` is already SI (metres, radians), as TORCS's ``GfParmGetNum`` reads it;
* a missing ``lg`` / ``radius`` / ``arc`` reads as 0 (TORCS's default), so it is reported as a
  bad segment rather than guessed;
* a turn whose ``end radius`` differs from ``radius`` (a spiral) is laid as ``steps`` arcs
  (default 1, as TORCS) with radii stepping linearly, total length ``(r + r_end) / 2 * arc``.

Real files declare external entities in their DOCTYPE (``<!ENTITY default-surfaces SYSTEM
"data/tracks/surfaces.xml">``, then ``&default-surfaces;``) that a plain XML parser rejects.
The DOCTYPE is read here: internal entities are expanded, an external one is inlined when its
file exists beside the track file, and otherwise dropped (they hold surfaces and other data the
geometry does not need). No entity is ever fetched from the network.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from macrolab.errors import DataFileError
from macrolab.tracks.geometry import Segment, Track

#: TORCS unit names and their factor to SI (metres, radians), as in TORCS's tgf parameters.
UNITS_TO_SI: dict[str, float] = {
    "m": 1.0,
    "M": 1.0,
    "km": 1000.0,
    "cm": 0.01,
    "mm": 0.001,
    "ft": 0.3048,
    "feet": 0.3048,
    "foot": 0.3048,
    "in": 0.0254,
    "inch": 0.0254,
    "inches": 0.0254,
    "mi": 1609.344,
    "deg": math.pi / 180.0,
    "rad": 1.0,
}

_PREDEFINED_ENTITIES = {"amp", "lt", "gt", "quot", "apos"}
_DOCTYPE = re.compile(r"<!DOCTYPE\s[^\[>]*(\[(?P<subset>.*?)\])?\s*>", re.DOTALL)
_ENTITY = re.compile(
    r"<!ENTITY\s+(?P<param>%\s+)?(?P<name>[\w.:-]+)\s+"
    r"(?:(?:SYSTEM|PUBLIC\s+(?:\"[^\"]*\"|'[^']*'))\s+(?:\"(?P<system>[^\"]*)\"|'(?P<system2>[^']*)')"
    r"|\"(?P<value>[^\"]*)\"|'(?P<value2>[^']*)')\s*>",
    re.DOTALL,
)
_ENTITY_REFERENCE = re.compile(r"&([\w.:-]+);")
_SEGMENT_LISTS = ("segments", "Track Segments")


def read_torcs_xml(path: str | Path) -> Track:
    """Read a TORCS track XML file into a (not yet validated) :class:`Track`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise DataFileError(path, f"cannot read track file: {error}") from None
    root = _parse(path, text)
    main = _find_section(root, "Main Track")
    if main is None:
        raise DataFileError(path, 'no <section name="Main Track">: not a TORCS track file')
    width = _attnum(path, main, "width", where="Main Track")
    if width is None:
        raise DataFileError(path, "Main Track has no width")
    segment_list = None
    for name in _SEGMENT_LISTS:
        segment_list = _child_section(main, name)
        if segment_list is not None:
            break
    if segment_list is None:
        raise DataFileError(path, 'Main Track has no <section name="segments">')
    segments: list[Segment] = []
    for element in segment_list.findall("section"):
        segments.extend(_segments_of(path, element))
    if not segments:
        raise DataFileError(path, "the segments section is empty")
    header = _find_section(root, "Header")
    name = _attstr(header, "name") if header is not None else None
    return Track(
        name=name or root.get("name") or path.stem,
        width_m=width,
        segments=tuple(segments),
        closed=True,
        source=str(path),
    )


def _parse(path: Path, text: str) -> ET.Element:
    entities: dict[str, str] = {}
    doctype = _DOCTYPE.search(text)
    if doctype is not None:
        for match in _ENTITY.finditer(doctype.group("subset") or ""):
            if match.group("param"):
                continue
            name = match.group("name")
            system = match.group("system") or match.group("system2")
            if system is not None:
                entities[name] = _external_entity(path, system)
            else:
                entities[name] = match.group("value") or match.group("value2") or ""
        text = text[: doctype.start()] + text[doctype.end() :]
    text = re.sub(r"^\s*<\?xml[^>]*\?>", "", text)

    def expand(match: re.Match[str]) -> str:
        name = match.group(1)
        if name in _PREDEFINED_ENTITIES:
            return match.group(0)
        if name not in entities:
            raise DataFileError(path, f"undeclared entity &{name};")
        return entities[name]

    for _ in range(8):  # entities may refer to entities
        expanded = _ENTITY_REFERENCE.sub(expand, text)
        if expanded == text:
            break
        text = expanded
    try:
        return ET.fromstring(text)
    except ET.ParseError as error:
        raise DataFileError(path, f"not valid XML: {error}") from None


def _external_entity(path: Path, system: str) -> str:
    target = (path.parent / system).resolve()
    if "://" in system or not target.is_file():
        return ""
    content = target.read_text(encoding="utf-8", errors="replace")
    content = re.sub(r"^\s*<\?xml[^>]*\?>", "", content)
    return _DOCTYPE.sub("", content)


def _find_section(root: ET.Element, name: str) -> ET.Element | None:
    for element in root.iter("section"):
        if element.get("name") == name:
            return element
    return None


def _child_section(parent: ET.Element, name: str) -> ET.Element | None:
    for element in parent.findall("section"):
        if element.get("name") == name:
            return element
    return None


def _attstr(section: ET.Element, name: str) -> str | None:
    for element in section.findall("attstr"):
        if element.get("name") == name:
            return element.get("val")
    return None


def _attnum(path: Path, section: ET.Element, name: str, *, where: str) -> float | None:
    for element in section.findall("attnum"):
        if element.get("name") != name:
            continue
        raw = element.get("val")
        try:
            value = float(raw)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise DataFileError(path, f"{where}: {name} must be a number, got {raw!r}") from None
        unit = element.get("unit")
        if unit is None or unit == "":
            return value
        if unit not in UNITS_TO_SI:
            raise DataFileError(
                path,
                f"{where}: {name} has unit {unit!r}; known units: {', '.join(UNITS_TO_SI)}",
            )
        return value * UNITS_TO_SI[unit]
    return None


def _segments_of(path: Path, element: ET.Element) -> list[Segment]:
    name = element.get("name") or "?"
    where = f"segment {name!r}"
    kind = _attstr(element, "type")
    if kind == "str":
        length = _attnum(path, element, "lg", where=where)
        if length is None:
            raise DataFileError(path, f"{where}: a straight needs lg")
        return [Segment.straight(name, length)]
    if kind not in ("lft", "rgt"):
        raise DataFileError(
            path, f"{where}: unknown segment type {kind!r}; expected one of: str, lft, rgt"
        )
    radius = _attnum(path, element, "radius", where=where)
    arc = _attnum(path, element, "arc", where=where)
    if radius is None or arc is None:
        raise DataFileError(path, f"{where}: a turn needs radius and arc")
    end_radius = _attnum(path, element, "end radius", where=where)
    if end_radius is None or end_radius == radius:
        return [Segment.arc(name, kind, radius, arc)]
    steps_value = _attnum(path, element, "steps", where=where) or 1.0
    steps = max(1, int(steps_value))
    if not end_radius > 0:
        raise DataFileError(path, f"{where}: end radius must be > 0 m, got {end_radius}")
    step_radius = (end_radius - radius) / steps
    return [
        Segment.arc(
            f"{name}" if steps == 1 else f"{name}.{i + 1}",
            kind,
            radius + (i + 0.5) * step_radius,
            arc / steps,
        )
        for i in range(steps)
    ]
