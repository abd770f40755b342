"""Import TORCS / Speed Dreams track XML files (``<params>`` track descriptions).

What is read, with TORCS 1.3's own rules (``src/modules/track/track4.cpp``):

* the ``Main Track`` section's ``width`` (one width per track in TORCS 1.3) and its ``segments``
  (TORCS) or ``Track Segments`` (Speed Dreams) list;
* per segment ``type`` (``str`` / ``lft`` / ``rgt``), ``lg`` for straights, ``radius``,
  ``end radius`` and ``arc`` for turns, each converted from its ``unit`` attribute;
* a turn whose ``end radius`` differs from ``radius`` is laid as TORCS lays it: ``steps``
  pieces, from ``profil steps`` or else ``int(length / profil steps length) + 1`` (the
  segment's ``profil steps length``, else the Main Track's), all of one length, radii stepping
  evenly from ``radius`` to ``end radius``, and that length scaled so the arcs add up to
  ``arc``; with one step (a ``linear`` profile, or no step length) TORCS keeps the start
  radius and a length of ``(radius + end radius) / 2 * arc``, and so does this importer;
* elevation and banking (``z start``/``z end`` and their ``left``/``right`` forms, ``grade``,
  ``banking start``/``banking end``) as TORCS derives them, and the widths of the left and right
  sides per segment: kept on each :class:`~macrolab.tracks.geometry.Segment` as data (the flat
  simulators ignore them); heights are linear along a subdivided turn (TORCS uses a spline).

TORCS semantics kept on purpose: a value without ``unit`` is already SI (metres, radians), as
``GfParmGetNum`` reads it; a missing ``lg`` / ``radius`` / ``arc`` is a bad segment, not a guess.

Entities: real files declare external entities in their DOCTYPE (``<!ENTITY default-surfaces
SYSTEM "../../../data/tracks/surfaces.xml">``, then ``&default-surfaces;``). Parsing goes through
``defusedxml``'s expat parser, with its entity rules replaced by these: an external entity is
read only when its path is relative and resolves (symbolic links followed) to an ``.xml`` file
inside the track's own folder or inside TORCS's data folder (:func:`torcs_data_dirs`), and is left empty when that file
does not exist (they hold surfaces and objects, not geometry); never an absolute path, a ``..`` that leaves those folders, or a URL; parameter and unparsed entities are
refused; an entity may nest at most :data:`MAX_ENTITY_DEPTH` deep, expand to at most
:data:`MAX_ENTITY_CHARS` characters, and the whole expanded document is capped at
:data:`MAX_DOCUMENT_CHARS`. An undeclared entity is skipped where the file names an external
DTD (as expat, and so TORCS, does: ``e-track-4`` uses ``&default-objects;`` without declaring it)
and an error otherwise. Every refusal is one line naming the file and the entity.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError, TreeBuilder
from xml.parsers import expat

from defusedxml.ElementTree import DefusedXMLParser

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
    "%": 0.01,
}

#: Limits on what a track file may make the parser do (TORCS's own files stay far below).
MAX_FILE_BYTES = 8 * 1024 * 1024
MAX_ENTITY_DEPTH = 4
MAX_ENTITY_CHARS = 1024 * 1024
MAX_DOCUMENT_CHARS = 16 * 1024 * 1024

#: Where TORCS installs its data (the folder holding ``tracks/`` and ``data/``); the
#: environment variable ``MACROLAB_TORCS_DIR`` adds one.
TORCS_INSTALL_DIRS: tuple[str, ...] = (
    "/usr/share/games/torcs",
    "/usr/local/share/games/torcs",
    "/usr/share/torcs",
    "/usr/local/share/torcs",
)

_SEGMENT_LISTS = ("segments", "Track Segments")
_ENTITY_REFERENCE = re.compile(r"&([^;&\s]+);")
_TEXT_DECLARATION = re.compile(r"^\s*<\?xml[^>]*\?>")
_UNSET = -100000.0  # TORCS's "not given" for z start / z end / grade


def torcs_data_dirs() -> list[Path]:
    """TORCS's data folders on this machine (``<install>/data``), resolved, that exist."""
    roots = list(TORCS_INSTALL_DIRS)
    extra = os.environ.get("MACROLAB_TORCS_DIR")
    if extra:
        roots.insert(0, extra)
    found = []
    for root in roots:
        data = Path(root).expanduser() / "data"
        if data.is_dir():
            found.append(data.resolve())
    return found


def torcs_track_files() -> dict[str, Path]:
    """The installed TORCS tracks: ``{name: file}`` (``aalborg``, ``e-track-5``, ...), from the
    ``tracks/<category>/<name>/<name>.xml`` files beside each of :func:`torcs_data_dirs`."""
    found: dict[str, Path] = {}
    for data in torcs_data_dirs():
        for path in sorted(data.parent.glob("tracks/*/*/*.xml")):
            if path.stem == path.parent.name:
                found.setdefault(path.stem, path)
    return found


def read_torcs_xml(path: str | Path) -> Track:
    """Read a TORCS track XML file into a (not yet validated) :class:`Track`."""
    path = Path(path)
    root = parse_track_xml(path)
    main = _find_section(root, "Main Track")
    if main is None:
        raise DataFileError(path, 'no <section name="Main Track">: not a TORCS track file')
    width = _attnum(path, main, "width", where="Main Track")
    if width is None:
        raise DataFileError(path, "Main Track has no width")
    if not width > 0:
        raise DataFileError(path, f"Main Track: width must be > 0 m, got {width}")
    segment_list = None
    for name in _SEGMENT_LISTS:
        segment_list = _child_section(main, name)
        if segment_list is not None:
            break
    if segment_list is None:
        raise DataFileError(path, 'Main Track has no <section name="segments">')
    layer = _Layer(path, main, width)
    segments: list[Segment] = []
    for element in segment_list.findall("section"):
        segments.extend(layer.segments_of(element))
    if not segments:
        raise DataFileError(path, "the segments section is empty")
    header = _find_section(root, "Header")
    name = _attstr(header, "name") if header is not None else None
    name = " ".join((name or root.get("name") or path.stem).split())[:200]
    return Track(
        name=name,
        width_m=width,
        segments=tuple(segments),
        closed=True,
        source=str(path),
    )


# -- parsing ------------------------------------------------------------------------------
def parse_track_xml(path: Path) -> Element:
    """Parse a track file under the entity rules of the module docstring; one line if refused."""
    data = _read_bounded(path, path, what="track file")
    parser = _TrackParser(path)
    try:
        parser.feed(data)
        return parser.close()
    except ParseError as error:
        raise DataFileError(path, f"not valid XML: {error}") from None
    except RecursionError:
        raise DataFileError(path, "not valid XML: elements nested too deeply") from None


def _read_bounded(path: Path, source: Path, *, what: str) -> str:
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise DataFileError(source, f"cannot read {what} {path}: {error.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise DataFileError(source, f"{what} {path} is larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        # TORCS's data/tracks/objects.xml says UTF-8 but has Latin-1 bytes in a comment
        text = raw.decode("latin-1")
    return _TEXT_DECLARATION.sub("", text.lstrip("\ufeff"), count=1)


class _CappedTreeBuilder(TreeBuilder):
    """An ElementTree builder that refuses a document expanding past MAX_DOCUMENT_CHARS."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path
        self.chars = 0

    def _count(self, n: int) -> None:
        self.chars += n
        if self.chars > MAX_DOCUMENT_CHARS:
            raise DataFileError(
                self.path,
                f"the document expands past {MAX_DOCUMENT_CHARS} characters (entity expansion?)",
            )

    def start(self, tag: Any, attrs: dict[str, str]) -> Element:
        self._count(len(tag) + sum(len(k) + len(v) for k, v in attrs.items()))
        return super().start(tag, attrs)

    def data(self, data: str) -> None:
        self._count(len(data))
        super().data(data)


class _TrackParser(DefusedXMLParser):
    """defusedxml's parser with the entity rules of this module instead of "no entities"."""

    def __init__(self, path: Path) -> None:
        super().__init__(
            target=_CappedTreeBuilder(path),
            forbid_dtd=False,
            forbid_entities=True,
            forbid_external=True,
        )
        self.path = path
        self.folder = path.resolve().parent
        self.roots = [self.folder, *torcs_data_dirs()]
        self.sizes: dict[str, int] = {}
        self.depths: dict[str, int] = {}
        self.names_by_system: dict[str, str] = {}
        self.external_depth = 0
        # an undeclared entity where the DTD is external: skipped, as expat (and TORCS) do
        self.parser.SkippedEntityHandler = self._skipped

    def _skipped(self, name: str, is_parameter_entity: bool) -> None:
        return None

    def defused_entity_decl(
        self,
        name: str,
        is_parameter_entity: bool,
        value: str | None,
        base: str | None,
        sysid: str | None,
        pubid: str | None,
        notation_name: str | None,
    ) -> None:
        if is_parameter_entity:
            raise DataFileError(self.path, f"parameter entity %{name}; refused")
        if notation_name is not None:
            raise DataFileError(self.path, f"unparsed entity &{name}; refused")
        if value is not None:
            references = _ENTITY_REFERENCE.findall(value)
            size = len(value) + sum(self.sizes.get(ref, 0) - len(ref) - 2 for ref in references)
            depth = 1 + max((self.depths.get(ref, 0) for ref in references), default=0)
            self._check_entity(name, size, depth)
            self.sizes[name], self.depths[name] = size, depth
            return
        target = self._resolve(name, sysid or "")
        size = target.stat().st_size if target.is_file() else 0
        self._check_entity(name, size, 1)
        self.sizes[name], self.depths[name] = size, 1
        self.names_by_system.setdefault(sysid or "", name)

    def defused_unparsed_entity_decl(
        self, name: str, base: str | None, sysid: str | None, pubid: str | None, notation: str
    ) -> None:
        raise DataFileError(self.path, f"unparsed entity &{name}; refused")

    def _check_entity(self, name: str, size: int, depth: int) -> None:
        if depth > MAX_ENTITY_DEPTH:
            raise DataFileError(
                self.path, f"entity &{name}; nests {depth} deep (at most {MAX_ENTITY_DEPTH})"
            )
        if size > MAX_ENTITY_CHARS:
            raise DataFileError(
                self.path,
                f"entity &{name}; expands to {size} characters (at most {MAX_ENTITY_CHARS})",
            )

    def _resolve(self, name: str, system: str) -> Path:
        where = f"entity &{name}; ({system!r})"
        if not system or "://" in system or ":" in system.split("/")[0]:
            raise DataFileError(self.path, f"{where}: only relative file paths are read")
        if Path(system).is_absolute() or system.startswith(("/", "\\", "~")):
            raise DataFileError(
                self.path,
                f"{where}: an absolute path; only files in the track's folder or TORCS's data "
                "folder are read",
            )
        target = (self.folder / system).resolve()
        if not any(target.is_relative_to(root) for root in self.roots):
            raise DataFileError(
                self.path,
                f"{where}: resolves outside the track's folder and TORCS's data folder; refused",
            )
        if target.suffix.lower() != ".xml":
            raise DataFileError(self.path, f"{where}: only .xml files are read")
        return target

    def defused_external_entity_ref_handler(
        self, context: str, base: str | None, sysid: str | None, pubid: str | None
    ) -> int:
        name = self.names_by_system.get(sysid or "", "?")
        target = self._resolve(name, sysid or "")
        if not target.is_file():
            return 1  # a missing surfaces / objects file: the geometry does not need it
        if self.external_depth >= MAX_ENTITY_DEPTH:
            raise DataFileError(self.path, f"external entities nest deeper than {MAX_ENTITY_DEPTH}")
        text = _read_bounded(target, self.path, what="entity file")
        child = self.parser.ExternalEntityParserCreate(context, "utf-8")
        child.SkippedEntityHandler = self._skipped
        self.external_depth += 1
        try:
            child.Parse(text.encode("utf-8"), True)
        except expat.ExpatError as error:
            raise DataFileError(
                self.path, f"entity file {target}: not valid XML: {error}"
            ) from None
        finally:
            self.external_depth -= 1
        return 1


# -- the track's sections --------------------------------------------------------------------
def _find_section(root: Element, name: str) -> Element | None:
    for element in root.iter("section"):
        if element.get("name") == name:
            return element
    return None


def _child_section(parent: Element, name: str) -> Element | None:
    for element in parent.findall("section"):
        if element.get("name") == name:
            return element
    return None


def _attstr(section: Element, name: str) -> str | None:
    for element in section.findall("attstr"):
        if element.get("name") == name:
            return element.get("val")
    return None


def _attnum(path: Path, section: Element | None, name: str, *, where: str) -> float | None:
    if section is None:
        return None
    for element in section.findall("attnum"):
        if element.get("name") != name:
            continue
        raw = element.get("val")
        try:
            value = float(raw)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            shown = raw if raw is None or len(raw) <= 40 else raw[:40] + "..."
            raise DataFileError(path, f"{where}: {name} must be a number, got {shown!r}") from None
        if not math.isfinite(value):
            raise DataFileError(path, f"{where}: {name} must be a finite number, got {raw!r}")
        unit = element.get("unit")
        if unit is None or unit == "":
            return value
        if unit not in UNITS_TO_SI:
            shown_unit = unit if len(unit) <= 20 else unit[:20] + "..."
            raise DataFileError(
                path,
                f"{where}: {name} has unit {shown_unit!r}; known units: {', '.join(UNITS_TO_SI)}",
            )
        return value * UNITS_TO_SI[unit]
    return None


_SIDES = ("Left Side", "Right Side")


class _Layer:
    """Lays the segments one after another, carrying what TORCS carries from one to the next."""

    def __init__(self, path: Path, main: Element, width: float) -> None:
        self.path = path
        self.width = width
        self.step_length = _attnum(path, main, "profil steps length", where="Main Track") or 0.0
        self.z_end_left = self.z_end_right = 0.0
        self.grade = _UNSET
        # side widths at the end of the previous segment (TORCS's sideEndWidth)
        self.side_end = [
            _attnum(path, _child_section(main, side), "width", where=f"Main Track {side}") or 0.0
            for side in _SIDES
        ]

    def segments_of(self, element: Element) -> list[Segment]:
        path = self.path
        name = element.get("name") or "?"
        where = f"segment {name!r}"
        kind = _attstr(element, "type")
        if kind not in ("str", "lft", "rgt"):
            shown = kind if kind is None or len(kind) <= 20 else kind[:20] + "..."
            raise DataFileError(
                path, f"{where}: unknown segment type {shown!r}; expected one of: str, lft, rgt"
            )

        def num(key: str) -> float | None:
            return _attnum(path, element, key, where=where)

        radius = end_radius = arc = 0.0
        if kind == "str":
            length = num("lg")
            if length is None:
                raise DataFileError(path, f"{where}: a straight needs lg")
        else:
            radius_value, arc_value = num("radius"), num("arc")
            if radius_value is None or arc_value is None:
                raise DataFileError(path, f"{where}: a turn needs radius and arc")
            radius, arc = radius_value, arc_value
            end_value = num("end radius")
            end_radius = radius if end_value is None else end_value
            for key, value in (("radius", radius), ("end radius", end_radius)):
                if not value > 0:
                    raise DataFileError(path, f"{where}: {key} must be > 0 m, got {value:g}")
            length = (radius + end_radius) / 2.0 * arc
        z = self._elevation(num, length)
        sides = self._sides(element, where)

        steps = 1
        if kind != "str" and end_radius != radius:
            profile = _attstr(element, "profil") or "spline"
            if profile == "spline":
                steps = int(num("profil steps") or 1.0)
                if steps == 1:
                    step_length = num("profil steps length")
                    step_length = self.step_length if step_length is None else step_length
                    steps = int(length / step_length) + 1 if step_length else 1
            if not 1 <= steps <= 10000:
                raise DataFileError(path, f"{where}: {steps} profile steps (expected 1..10000)")
        pieces = _turn_pieces(kind, radius, end_radius, arc, length, steps)
        out = []
        for i, (radius_i, arc_i, length_i) in enumerate(pieces):
            a, b = i / len(pieces), (i + 1) / len(pieces)
            base = (
                Segment.straight(name, length_i)
                if kind == "str"
                else Segment.arc(
                    name if len(pieces) == 1 else f"{name}.{i + 1}", kind, radius_i, arc_i
                )
            )
            out.append(
                replace(
                    base,
                    z_start_m=_lerp(z[0], z[1], a),
                    z_end_m=_lerp(z[0], z[1], b),
                    bank_start_rad=_lerp(z[2], z[3], a),
                    bank_end_rad=_lerp(z[2], z[3], b),
                    side_widths_m=(
                        _lerp(sides[0], sides[1], a),
                        _lerp(sides[0], sides[1], b),
                        _lerp(sides[2], sides[3], a),
                        _lerp(sides[2], sides[3], b),
                    ),
                )
            )
        return out

    def _elevation(self, num: Any, length: float) -> tuple[float, float, float, float]:
        """``(z start, z end, banking start, banking end)`` of the centreline, as TORCS does."""
        zsl, zsr = self.z_end_left, self.z_end_right
        zsl = _given(num("z start left"), zsl)
        zsr = _given(num("z start right"), zsr)
        zel = _given(num("z end left"), self.z_end_left)
        zer = _given(num("z end right"), self.z_end_right)
        zs = _given(num("z start"), _UNSET)
        ze = _given(num("z end"), _UNSET)
        self.grade = _given(num("grade"), self.grade)
        if zs != _UNSET:
            zsl = zsr = zs
        else:
            zs = (zsl + zsr) / 2.0
        if ze != _UNSET:
            zel = zer = ze
        elif self.grade != _UNSET:
            ze = zs + length * self.grade
        else:
            ze = (zel + zer) / 2.0
        bank_start = _given(num("banking start"), math.atan2(zsl - zsr, self.width))
        bank_end = _given(num("banking end"), math.atan2(zel - zer, self.width))
        half = self.width / 2.0
        self.z_end_left = ze + math.tan(bank_end) * half
        self.z_end_right = ze - math.tan(bank_end) * half
        return zs, ze, bank_start, bank_end

    def _sides(self, element: Element, where: str) -> tuple[float, float, float, float]:
        out: list[float] = []
        for i, side in enumerate(_SIDES):
            section = _child_section(element, side)
            start = _given(
                _attnum(self.path, section, "start width", where=f"{where} {side}"),
                self.side_end[i],
            )
            width = _given(_attnum(self.path, section, "width", where=f"{where} {side}"), start)
            end = _given(_attnum(self.path, section, "end width", where=f"{where} {side}"), width)
            self.side_end[i] = end
            out.extend((start, end))
        return out[0], out[1], out[2], out[3]


def _turn_pieces(
    kind: str, radius: float, end_radius: float, arc: float, length: float, steps: int
) -> Iterable[tuple[float, float, float]]:
    """``(radius, arc, length)`` of each piece TORCS lays for one segment."""
    if kind == "str":
        return [(0.0, 0.0, length)]
    if end_radius == radius:
        return [(radius, arc, length)]
    piece_length = length / steps
    if steps == 1:
        # TORCS: one step keeps the start radius over the mean-radius length
        return [(radius, piece_length / radius, piece_length)]
    step = (end_radius - radius) / (steps - 1)
    radii = [radius + i * step for i in range(steps)]
    piece_length *= arc / sum(piece_length / r for r in radii)
    return [(r, piece_length / r, piece_length) for r in radii]


def _given(value: float | None, default: float) -> float:
    return default if value is None else value


def _lerp(a: float, b: float, t: float) -> float:
    return a + (b - a) * t
