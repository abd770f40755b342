"""Track geometry in TORCS's vocabulary: straights (``str``) and arcs (``lft`` / ``rgt``).

A :class:`Track` is a width, an orientation and a chain of :class:`Segment` pieces laid end to
end from the start line at the origin heading along +x. It answers where a world point is
relative to the track (:meth:`Track.project`: distance along, lateral offset, heading error,
curvature now and ahead), samples its centreline and edges for rendering and walls, and hands
compiled code the same geometry as two float64 arrays (:meth:`Track.arrays`, layout in
:mod:`macrolab.tracks.kernels`). Every query runs the kernels of that module, so Python callers
and compiled simulators share one meaning.

Tracks are loaded by :func:`macrolab.tracks.loading.load_track` from a YAML file
(``conf/tracks/<name>.yaml``, format in ``docs/simulators.md``) or a TORCS / Speed Dreams track XML
(:mod:`macrolab.tracks.torcs_xml`). This module imports neither: both readers build on it, so the
imports run one way (geometry < torcs_xml < loading).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from macrolab.errors import DataFileError
from macrolab.tracks import kernels

SEGMENT_TYPES: tuple[str, ...] = ("str", "lft", "rgt")
ORIENTATIONS: tuple[str, ...] = ("anticlockwise", "clockwise")

#: Default closure tolerance: the end of the last piece must meet the start line this closely.
CLOSURE_TOLERANCE_M = 1.0
CLOSURE_TOLERANCE_RAD = math.radians(1.0)


@dataclass(frozen=True)
class Segment:
    """One piece of track: a straight of ``length_m`` or an arc of ``radius_m`` and ``arc_rad``.

    ``type`` is TORCS's: ``str`` (straight), ``lft`` (arc turning left, anticlockwise),
    ``rgt`` (arc turning right). For arcs ``length_m`` is ``radius_m * arc_rad``.

    The rest is kept as data, read from TORCS files and ignored by the flat simulators: the
    centreline's height at the piece's start and end (``z_*_m``), the banking there (``bank_*``,
    rad, positive: the left edge higher), and the widths of the sides beyond the track's edges
    (``side_widths_m``: left start, left end, right start, right end), which vary per segment.
    """

    name: str
    type: str
    length_m: float
    radius_m: float = 0.0
    arc_rad: float = 0.0
    z_start_m: float = 0.0
    z_end_m: float = 0.0
    bank_start_rad: float = 0.0
    bank_end_rad: float = 0.0
    side_widths_m: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def straight(cls, name: str, length_m: float) -> Segment:
        """A straight piece."""
        return cls(name, "str", float(length_m))

    @classmethod
    def arc(cls, name: str, direction: str, radius_m: float, arc_rad: float) -> Segment:
        """An arc turning ``direction`` (``lft`` or ``rgt``)."""
        return cls(
            name, direction, float(radius_m) * float(arc_rad), float(radius_m), float(arc_rad)
        )

    @property
    def curvature(self) -> float:
        """Signed curvature (1/m): positive for ``lft``, negative for ``rgt``, 0 for ``str``."""
        if self.type == "str":
            return 0.0
        return (1.0 if self.type == "lft" else -1.0) / self.radius_m


@dataclass(frozen=True)
class Section:
    """A stretch of track to time, from ``start_m`` to ``end_m`` along it.

    On a closed track ``end_m < start_m`` means the section runs through the start line.
    """

    name: str
    start_m: float
    end_m: float


#: The name of the section an episode drives by default (``simulator.section: default``): the
#: track file's own ``default`` section if it names one, else :meth:`Track.default_section`.
DEFAULT_SECTION = "default"
#: What counts as a corner (:meth:`Track.corners`): consecutive arcs turning one way, each of
#: radius at most this (wider bends are driven flat out, like straights) ...
CORNER_MAX_RADIUS_M = 400.0
#: ... that turn at least this much together (a kink is not a corner).
CORNER_MIN_TURN_DEG = 20.0
#: The computed default section: from the start line through this many corners ...
DEFAULT_SECTION_CORNERS = 1
#: ... and this far past the last one's exit (E-Track 5's own default ends 58.7 m past t1).
DEFAULT_SECTION_RUN_OUT_M = 60.0


@dataclass(frozen=True)
class Corner:
    """A corner: ``start_m`` .. ``end_m`` along the track, turning ``direction`` by ``turn_rad``."""

    start_m: float
    end_m: float
    direction: str
    turn_rad: float
    min_radius_m: float


@dataclass(frozen=True)
class TrackPosition:
    """Where a point is relative to the track (see :meth:`Track.project`)."""

    s_m: float
    lateral_m: float
    segment: int
    track_heading: float
    heading_error: float
    curvature: float
    curvature_ahead: float


@dataclass
class Track:
    """A track: width, orientation and a chain of pieces starting at the origin along +x.

    Build one with :func:`load_track`, :func:`track_from_mapping` or directly; check it with
    :meth:`validate` (loaders do).
    """

    name: str
    width_m: float
    segments: tuple[Segment, ...]
    closed: bool = True
    sections: Mapping[str, Section] = field(default_factory=dict)
    source: str = "<memory>"
    _table: np.ndarray = field(init=False, repr=False)
    _info: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.segments = tuple(self.segments)
        self._table, self._info = _build_arrays(self.segments, self.width_m, self.closed)

    # -- whole-track facts -------------------------------------------------------------
    @property
    def length_m(self) -> float:
        """Centreline length (m)."""
        return float(self._info[kernels.INFO_LENGTH])

    @property
    def half_width_m(self) -> float:
        """Half the width (m): the lateral offset where the track edge is."""
        return 0.5 * self.width_m

    @property
    def total_turn_rad(self) -> float:
        """Net heading change over the whole chain (+2 pi for an anticlockwise loop)."""
        return float(self._info[kernels.INFO_TOTAL_TURN])

    @property
    def orientation(self) -> str:
        """``anticlockwise`` or ``clockwise``, from the net turning."""
        return "anticlockwise" if self.total_turn_rad >= 0 else "clockwise"

    @property
    def min_radius_m(self) -> float:
        """The tightest arc's radius (inf for a track of straights)."""
        radii = [seg.radius_m for seg in self.segments if seg.type != "str"]
        return min(radii) if radii else math.inf

    def end_pose(self) -> tuple[float, float, float]:
        """``(x, y, heading)`` at the end of the last piece (heading unwrapped)."""
        last = self._table[-1]
        x, y, _ = kernels._piece_point(
            self._table, len(self.segments) - 1, last[kernels.SEG_LENGTH]
        )
        return (
            float(x),
            float(y),
            float(
                last[kernels.SEG_HEADING] + last[kernels.SEG_CURVATURE] * last[kernels.SEG_LENGTH]
            ),
        )

    def closure_error(self) -> tuple[float, float]:
        """How far the end misses the start: ``(distance_m, heading_rad)``."""
        x, y, heading = self.end_pose()
        return math.hypot(x, y), abs(kernels.wrap_angle(heading))

    def validate(
        self,
        *,
        closure_tolerance_m: float = CLOSURE_TOLERANCE_M,
        closure_tolerance_rad: float = CLOSURE_TOLERANCE_RAD,
    ) -> None:
        """Raise :class:`DataFileError` naming the file and piece if the track is unusable."""
        if not self.width_m > 0:
            raise DataFileError(self.source, f"width must be > 0 m, got {self.width_m}")
        if not self.segments:
            raise DataFileError(self.source, "the track has no segments")
        for seg in self.segments:
            check_segment(self.source, seg)
        if self.closed:
            gap, turn = self.closure_error()
            if gap > closure_tolerance_m or turn > closure_tolerance_rad:
                last = self.segments[-1].name
                raise DataFileError(
                    self.source,
                    f"track does not close: the end of the last segment {last!r} is {gap:.3f} m "
                    f"and {math.degrees(turn):.3f} deg from the start (tolerance "
                    f"{closure_tolerance_m} m, {math.degrees(closure_tolerance_rad):.3f} deg)",
                )
        for section in self.sections.values():
            self.check_section(section.start_m, section.end_m, where=f"section {section.name!r}")

    def check_section(self, start_m: float, end_m: float, *, where: str = "section") -> float:
        """The length of the stretch ``start_m`` -> ``end_m``, or a one-line error."""
        length = self.length_m
        for key, value in (("start_m", start_m), ("end_m", end_m)):
            if not (0.0 <= value <= length + 1e-9):
                beyond = "before the start line" if value < 0 else "past the end of the track"
                raise DataFileError(
                    self.source, f"{where}: {key} {value} m is {beyond} (0..{length:.2f} m)"
                )
        if end_m > start_m:
            return end_m - start_m
        if not self.closed:
            raise DataFileError(
                self.source,
                f"{where}: end_m {end_m} m must be after start_m {start_m} m on an open track",
            )
        return end_m + length - start_m

    # -- queries ------------------------------------------------------------------------
    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(segments, info)`` float64 arrays for compiled code (see :mod:`~macrolab.tracks.kernels`)."""
        return self._table, self._info

    def segment_at(self, s_m: float) -> Segment:
        """The piece containing distance ``s_m``."""
        return self.segments[kernels.segment_index(self._table, self._info, float(s_m))]

    def pose_at(self, s_m: float, lateral_m: float = 0.0) -> tuple[float, float, float]:
        """World ``(x, y, heading)`` ``lateral_m`` left of the centreline at ``s_m``."""
        x, y, heading = kernels.pose_at(self._table, self._info, float(s_m), float(lateral_m))
        return float(x), float(y), float(heading)

    def curvature_at(self, s_m: float) -> float:
        """Signed curvature at ``s_m`` (1/m, positive bends left)."""
        return float(kernels.curvature_at(self._table, self._info, float(s_m)))

    def mean_curvature(self, s_from: float, s_to: float) -> float:
        """Mean signed curvature over ``[s_from, s_to]`` (heading change / distance)."""
        return float(kernels.mean_curvature(self._table, self._info, float(s_from), float(s_to)))

    def project(
        self,
        x: float,
        y: float,
        heading: float = 0.0,
        *,
        hint: int = -1,
        lookahead_m: float = 50.0,
    ) -> TrackPosition:
        """Where the point ``(x, y)`` (facing ``heading``) is relative to the track.

        ``hint`` is the segment index of the previous projection of a moving point (faster and
        never jumps to another part of the track nearby); ``-1`` searches the whole track.
        ``curvature_ahead`` is the mean curvature over the next ``lookahead_m``.
        """
        s, lateral, seg = kernels.project(self._table, self._info, float(x), float(y), int(hint))
        track_heading = kernels.heading_at(self._table, self._info, s)
        return TrackPosition(
            s_m=float(s),
            lateral_m=float(lateral),
            segment=int(seg),
            track_heading=float(track_heading),
            heading_error=float(kernels.wrap_angle(heading - track_heading)),
            curvature=float(kernels.curvature_at(self._table, self._info, s)),
            curvature_ahead=float(
                kernels.mean_curvature(self._table, self._info, s, s + lookahead_m)
            ),
        )

    def sample(self, step_m: float = 2.0, lateral_m: float = 0.0) -> np.ndarray:
        """float64[n, 3] of ``(x, y, heading)`` every ~``step_m`` along a line parallel to the
        centreline, ``lateral_m`` to its left; includes every piece boundary, and (on a closed
        track) repeats the start point at the end so the polyline closes.
        """
        points = []
        for row in self._table:
            count = max(1, math.ceil(row[kernels.SEG_LENGTH] / step_m))
            for u in np.linspace(0.0, row[kernels.SEG_LENGTH], count, endpoint=False):
                points.append(row[kernels.SEG_START] + u)
        points.append(self.length_m)
        out = np.empty((len(points), 3))
        for j, s in enumerate(points):
            s_query = s if s < self.length_m else self.length_m - 1e-9
            out[j] = kernels.pose_at(self._table, self._info, s_query, float(lateral_m))
        if self.closed:
            out[-1] = out[0]
        return out

    def edges(self, step_m: float = 2.0, margin_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(left, right)`` float64[n, 2] polylines of the edges, ``margin_m`` outside them."""
        offset = self.half_width_m + margin_m
        left = self.sample(step_m, offset)[:, :2]
        right = self.sample(step_m, -offset)[:, :2]
        return left, right

    def section(self, name: str) -> Section:
        """A named section of this track (``default``: see :meth:`default_section`), or an
        error listing the known ones."""
        if name in self.sections:
            return self.sections[name]
        if name == DEFAULT_SECTION:
            return self.default_section()
        known = ", ".join(sorted({*self.sections, DEFAULT_SECTION}))
        raise DataFileError(self.source, f"no section {name!r}; known sections: {known}")

    def corners(
        self,
        *,
        max_radius_m: float = CORNER_MAX_RADIUS_M,
        min_turn_deg: float = CORNER_MIN_TURN_DEG,
    ) -> list[Corner]:
        """The corners in order from the start line: runs of consecutive arcs that turn the same
        way with radii up to ``max_radius_m`` and turn at least ``min_turn_deg`` together."""
        found: list[Corner] = []
        run: list[int] = []

        def close() -> None:
            if run:
                turn = sum(self.segments[i].arc_rad for i in run)
                if math.degrees(turn) >= min_turn_deg:
                    start = float(self._table[run[0], kernels.SEG_START])
                    last = self._table[run[-1]]
                    found.append(
                        Corner(
                            start,
                            float(last[kernels.SEG_START] + last[kernels.SEG_LENGTH]),
                            self.segments[run[0]].type,
                            turn,
                            min(self.segments[i].radius_m for i in run),
                        )
                    )
                run.clear()

        for i, seg in enumerate(self.segments):
            cornering = seg.type != "str" and seg.radius_m <= max_radius_m
            if not cornering or (run and self.segments[run[-1]].type != seg.type):
                close()
            if cornering:
                run.append(i)
        close()
        return found

    def default_section(
        self,
        corners: int = DEFAULT_SECTION_CORNERS,
        run_out_m: float = DEFAULT_SECTION_RUN_OUT_M,
    ) -> Section:
        """From the start line through the first ``corners`` corners and ``run_out_m`` beyond
        the last one's exit (capped at one lap): the section of a track whose file names none.

        A heuristic of ours, in track terms, so that a track gets a section of its own rather
        than E-Track 5's 390 m; a track without corners gets one lap.
        """
        found = self.corners()
        if corners < 1:
            raise DataFileError(self.source, f"section corners must be >= 1, got {corners}")
        if not found:
            return Section(DEFAULT_SECTION, 0.0, 0.0 if self.closed else self.length_m)
        exit_m = found[min(corners, len(found)) - 1].end_m
        end = min(exit_m + run_out_m, self.length_m)
        if self.closed and end >= self.length_m - 1e-6:
            end = 0.0
        return Section(DEFAULT_SECTION, 0.0, end)


def _build_arrays(
    segments: Sequence[Segment], width_m: float, closed: bool
) -> tuple[np.ndarray, np.ndarray]:
    table = np.zeros((len(segments), kernels.N_SEGMENT_COLUMNS))
    s = x = y = heading = 0.0
    for i, seg in enumerate(segments):
        length = float(seg.length_m)
        k = seg.curvature if seg.type in SEGMENT_TYPES and seg.radius_m > 0 else 0.0
        row = table[i]
        row[kernels.SEG_START] = s
        row[kernels.SEG_LENGTH] = length
        row[kernels.SEG_CURVATURE] = k
        row[kernels.SEG_X] = x
        row[kernels.SEG_Y] = y
        row[kernels.SEG_HEADING] = heading
        if k != 0.0:
            row[kernels.SEG_CENTRE_X] = x - math.sin(heading) / k
            row[kernels.SEG_CENTRE_Y] = y + math.cos(heading) / k
            end_heading = heading + k * length
            x = row[kernels.SEG_CENTRE_X] + math.sin(end_heading) / k
            y = row[kernels.SEG_CENTRE_Y] - math.cos(end_heading) / k
            heading = end_heading
        else:
            x += length * math.cos(heading)
            y += length * math.sin(heading)
        s += length
    info = np.zeros(kernels.N_INFO)
    info[kernels.INFO_LENGTH] = s
    info[kernels.INFO_HALF_WIDTH] = 0.5 * float(width_m)
    info[kernels.INFO_CLOSED] = 1.0 if closed else 0.0
    info[kernels.INFO_TOTAL_TURN] = heading
    return table, info


def check_segment(source: str, seg: Segment) -> None:
    """Refuse a piece that cannot be laid (unknown type, length, radius or arc out of range)."""
    where = f"segment {seg.name!r}"
    if seg.type not in SEGMENT_TYPES:
        raise DataFileError(
            source, f"{where}: unknown segment type {seg.type!r}; expected one of: str, lft, rgt"
        )
    if seg.type == "str":
        if not seg.length_m > 0:
            raise DataFileError(source, f"{where}: length must be > 0 m, got {seg.length_m}")
        return
    if not seg.radius_m > 0:
        raise DataFileError(source, f"{where}: radius must be > 0 m, got {seg.radius_m}")
    if not seg.arc_rad > 0:
        raise DataFileError(
            source, f"{where}: arc must be > 0, got {math.degrees(seg.arc_rad):.4g} deg"
        )
    if seg.arc_rad >= 2 * math.pi:
        raise DataFileError(
            source, f"{where}: arc must be < 360 deg, got {math.degrees(seg.arc_rad):.4g} deg"
        )
