"""Track geometry as numba kernels over two float64 arrays: one meaning for every caller.

A track is a chain of tangent-continuous pieces, straights and constant-radius arcs, given as

* ``segments``: float64[n, N_SEGMENT_COLUMNS], one row per piece, columns
  :data:`SEG_START` (distance along the track where it starts, m), :data:`SEG_LENGTH` (m),
  :data:`SEG_CURVATURE` (signed, 1/m: positive turns left, 0 for a straight),
  :data:`SEG_X`, :data:`SEG_Y`, :data:`SEG_HEADING` (start pose; heading in rad, unwrapped, so
  it accumulates the turning before the piece), :data:`SEG_CENTRE_X`, :data:`SEG_CENTRE_Y`
  (arc centre; unused for straights);
* ``info``: float64[N_INFO], :data:`INFO_LENGTH` (m), :data:`INFO_HALF_WIDTH` (m),
  :data:`INFO_CLOSED` (1.0 for a loop), :data:`INFO_TOTAL_TURN` (rad, the heading change over
  one lap: +2 pi for an anticlockwise loop).

The Python :class:`macrolab.tracks.geometry.Track` builds both (``track.arrays()``) and calls
these same kernels, and compiled simulators call them from inside their own ``@njit`` code.

Conventions: ``s`` is the distance along the centreline (m) from the start line, lateral
offset is positive to the left of the driving direction, headings are anticlockwise from +x.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from macrolab.compiling import announce

announce()  # one line on stderr if this process compiles a kernel

SEG_START = 0
SEG_LENGTH = 1
SEG_CURVATURE = 2
SEG_X = 3
SEG_Y = 4
SEG_HEADING = 5
SEG_CENTRE_X = 6
SEG_CENTRE_Y = 7
N_SEGMENT_COLUMNS = 8

INFO_LENGTH = 0
INFO_HALF_WIDTH = 1
INFO_CLOSED = 2
INFO_TOTAL_TURN = 3
N_INFO = 4

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    """The angle in [-pi, pi)."""
    return angle - TWO_PI * math.floor((angle + math.pi) / TWO_PI)


@njit(cache=True)
def wrap_distance(info: np.ndarray, s: float) -> float:
    """``s`` brought into [0, length): modulo on a loop, clamped on an open track."""
    length = info[INFO_LENGTH]
    if info[INFO_CLOSED] > 0.5:
        wrapped = s - length * math.floor(s / length)
        return 0.0 if wrapped >= length else wrapped
    return min(max(s, 0.0), length)


@njit(cache=True)
def segment_index(segments: np.ndarray, info: np.ndarray, s: float) -> int:
    """Index of the piece containing distance ``s`` (wrapped onto the track)."""
    s = wrap_distance(info, s)
    n = segments.shape[0]
    lo = 0
    hi = n - 1
    while lo < hi:  # last piece whose start is <= s
        mid = (lo + hi + 1) // 2
        if segments[mid, SEG_START] <= s:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True)
def pose_at(segments: np.ndarray, info: np.ndarray, s: float, lateral: float) -> tuple:
    """World ``(x, y, heading)`` of the point ``lateral`` m left of the centreline at ``s``.

    The heading returned is the track's direction there, wrapped to [-pi, pi).
    """
    s = wrap_distance(info, s)
    i = segment_index(segments, info, s)
    u = s - segments[i, SEG_START]
    k = segments[i, SEG_CURVATURE]
    heading = segments[i, SEG_HEADING] + k * u
    if k == 0.0:
        h0 = segments[i, SEG_HEADING]
        x = segments[i, SEG_X] + u * math.cos(h0)
        y = segments[i, SEG_Y] + u * math.sin(h0)
    else:
        x = segments[i, SEG_CENTRE_X] + math.sin(heading) / k
        y = segments[i, SEG_CENTRE_Y] - math.cos(heading) / k
    x -= math.sin(heading) * lateral
    y += math.cos(heading) * lateral
    return x, y, wrap_angle(heading)


@njit(cache=True)
def project_on_segment(segments: np.ndarray, i: int, x: float, y: float) -> tuple:
    """Project onto piece ``i``: ``(u, lateral, distance_squared)``.

    ``u`` is the unclamped distance along the piece (outside [0, length] when the point lies
    beyond its ends); ``distance_squared`` is to the nearest point of the piece itself.
    """
    length = segments[i, SEG_LENGTH]
    k = segments[i, SEG_CURVATURE]
    h0 = segments[i, SEG_HEADING]
    if k == 0.0:
        dx = x - segments[i, SEG_X]
        dy = y - segments[i, SEG_Y]
        c = math.cos(h0)
        sn = math.sin(h0)
        u = dx * c + dy * sn
        lateral = -dx * sn + dy * c
    else:
        vx = x - segments[i, SEG_CENTRE_X]
        vy = y - segments[i, SEG_CENTRE_Y]
        rho = math.sqrt(vx * vx + vy * vy)
        if k > 0.0:
            heading = math.atan2(vy, vx) + 0.5 * math.pi
        else:
            heading = math.atan2(vy, vx) - 0.5 * math.pi
        middle = h0 + 0.5 * k * length
        u = 0.5 * length + wrap_angle(heading - middle) / k
        lateral = (1.0 / abs(k) - rho) if k > 0.0 else (rho - 1.0 / abs(k))
    if 0.0 <= u <= length:
        return u, lateral, lateral * lateral
    end = 0.0 if u < 0.0 else length
    ex, ey, _ = _piece_point(segments, i, end)
    return u, lateral, (x - ex) * (x - ex) + (y - ey) * (y - ey)


@njit(cache=True)
def _piece_point(segments: np.ndarray, i: int, u: float) -> tuple:
    k = segments[i, SEG_CURVATURE]
    h0 = segments[i, SEG_HEADING]
    heading = h0 + k * u
    if k == 0.0:
        return segments[i, SEG_X] + u * math.cos(h0), segments[i, SEG_Y] + u * math.sin(h0), heading
    return (
        segments[i, SEG_CENTRE_X] + math.sin(heading) / k,
        segments[i, SEG_CENTRE_Y] - math.cos(heading) / k,
        heading,
    )


@njit(cache=True)
def _neighbour(info: np.ndarray, n: int, i: int, step: int) -> int:
    j = i + step
    if info[INFO_CLOSED] > 0.5:
        return j % n
    return min(max(j, 0), n - 1)


@njit(cache=True)
def project(segments: np.ndarray, info: np.ndarray, x: float, y: float, hint: int) -> tuple:
    """Project a world point onto the track: ``(s, lateral, segment)``.

    With ``hint >= 0`` (the piece the point was on last time), walk from it to the piece the
    point lies alongside, so a car is followed continuously even where the track passes close
    to itself; with ``hint < 0`` take the nearest piece over the whole track.
    """
    n = segments.shape[0]
    best = 0
    best_u = 0.0
    best_lateral = 0.0
    if hint < 0 or hint >= n:
        best_d2 = np.inf
        for i in range(n):
            u, lateral, d2 = project_on_segment(segments, i, x, y)
            if d2 < best_d2:
                best_d2 = d2
                best = i
                best_u = u
                best_lateral = lateral
    else:
        i = hint
        u, lateral, d2 = project_on_segment(segments, i, x, y)
        best, best_u, best_lateral, best_d2 = i, u, lateral, d2
        direction = 1 if u > segments[i, SEG_LENGTH] else (-1 if u < 0.0 else 0)
        for _ in range(n):
            if direction == 0:
                break
            j = _neighbour(info, n, i, direction)
            if j == i:
                break
            u, lateral, d2 = project_on_segment(segments, j, x, y)
            if d2 > best_d2:  # moving away: the corner gap between two pieces
                break
            best, best_u, best_lateral, best_d2 = j, u, lateral, d2
            i = j
            if direction > 0 and u <= segments[j, SEG_LENGTH]:
                break
            if direction < 0 and u >= 0.0:
                break
    length = segments[best, SEG_LENGTH]
    u = min(max(best_u, 0.0), length)
    return segments[best, SEG_START] + u, best_lateral, best


@njit(cache=True)
def heading_at(segments: np.ndarray, info: np.ndarray, s: float) -> float:
    """The track's direction at ``s`` (rad, wrapped)."""
    i = segment_index(segments, info, s)
    u = wrap_distance(info, s) - segments[i, SEG_START]
    return wrap_angle(segments[i, SEG_HEADING] + segments[i, SEG_CURVATURE] * u)


@njit(cache=True)
def curvature_at(segments: np.ndarray, info: np.ndarray, s: float) -> float:
    """Signed curvature at ``s`` (1/m, positive bends left)."""
    return segments[segment_index(segments, info, s), SEG_CURVATURE]


@njit(cache=True)
def unwrapped_heading(segments: np.ndarray, info: np.ndarray, s: float) -> float:
    """The track direction at ``s`` counting whole turns: continuous in ``s`` across laps."""
    length = info[INFO_LENGTH]
    laps = 0.0
    if info[INFO_CLOSED] > 0.5:
        laps = math.floor(s / length)
    s_on = wrap_distance(info, s)
    i = segment_index(segments, info, s_on)
    u = s_on - segments[i, SEG_START]
    return segments[i, SEG_HEADING] + segments[i, SEG_CURVATURE] * u + laps * info[INFO_TOTAL_TURN]


@njit(cache=True)
def mean_curvature(segments: np.ndarray, info: np.ndarray, s_from: float, s_to: float) -> float:
    """Mean signed curvature over ``[s_from, s_to]``: heading change / distance (1/m).

    On an open track the window is cut at the finish; an empty window gives the curvature at
    ``s_from``.
    """
    if info[INFO_CLOSED] < 0.5:
        length = info[INFO_LENGTH]
        s_from = min(max(s_from, 0.0), length)
        s_to = min(max(s_to, 0.0), length)
    if s_to - s_from <= 1e-9:
        return curvature_at(segments, info, s_from)
    turn = unwrapped_heading(segments, info, s_to) - unwrapped_heading(segments, info, s_from)
    return turn / (s_to - s_from)
