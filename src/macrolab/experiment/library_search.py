"""What a macro library allows, independent of learning: a beam search over macro sequences.

The learner's section time mixes two things: how good the macros are and how well the learner
uses them. :func:`beam_search_section_time` separates the first: from the section start it
runs every macro from each of the ``width`` most promising states, keeps the ``width`` best
(ranked by metres gained on a "ghost car" at ``ghost_mps``), drops those that left the track,
and returns the fastest finish found. It is open-loop (a sequence, not a policy) and heuristic:
its time is one the library can drive, so an upper bound on the best the library allows, not a
proof of optimality (a learner can beat it). The ghost's pace decides which states survive, and one
pace can prune every state that would have finished (a beam of 40 at 25 m/s finds nothing on
some libraries where 20 m/s finds 14.3 s), so :func:`best_beam_search` runs several paces and
keeps the fastest finish.

Built-in simulator only (it needs the compiled step to copy states); others return None.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from macrolab.simulators.track_driving import compiled as sim


@dataclass(frozen=True)
class SearchResult:
    """The fastest finish found and the macro sequence that drives it."""

    section_time_s: float | None
    macros: list[int]
    expanded: int


def beam_search_section_time(
    env: Any,
    library: Any,
    *,
    width: int = 40,
    ghost_mps: float = 25.0,
    max_decisions: int = 200,
    max_time_s: float = 60.0,
    patience: int = 20,
) -> SearchResult | None:
    """Best section time reachable with ``library`` on ``env``'s section (None if unsupported).

    States older than ``max_time_s`` (the learner's episode limit) are dropped, and the search
    stops when the furthest state has not got further for ``patience`` decisions: both bound it
    when no sequence finishes.
    """
    base = env.unwrapped
    if not hasattr(base, "compiled_arrays"):
        return None
    movements, ticks, offsets = library.packed()
    names = list(library.movement_names)
    try:
        order = [names.index(n) for n in ("steer", "accel", "brake")]
    except ValueError:
        return None
    movements = np.ascontiguousarray(np.asarray(movements, dtype=np.float64)[:, order])
    ticks = np.asarray(ticks, dtype=np.int64)
    offsets = np.asarray(offsets, dtype=np.int64)
    segments, info, car, course = base.compiled_arrays()
    start = sim.new_state()
    sim.reset(start, segments, info, course, float(getattr(base, "start_lateral_m", 0.0)),
              float(getattr(base, "start_speed_mps", 0.0)), 0.0)  # fmt: skip
    n_macros = len(offsets) - 1

    beam_states = start[None, :].copy()
    sequences: list[list[int]] = [[]]
    best_time, best_seq, expanded = None, [], 0
    furthest, stalled = -np.inf, 0
    for _ in range(max_decisions):
        after, status = _expand(beam_states, movements, ticks, offsets, segments, info, car, course)
        expanded += len(status)
        finished = np.flatnonzero(status == sim.FINISHED)
        if len(finished):
            times = after[finished, sim.S_FINISH_TIME]
            first = int(np.argmin(times))  # the first of equal times, in (state, macro) order
            if best_time is None or times[first] < best_time:
                row = int(finished[first])
                best_time = float(times[first])
                best_seq = [*sequences[row // n_macros], row % n_macros]
        running = np.flatnonzero((status == sim.RUNNING) & (after[:, sim.S_TIME] < max_time_s))
        if not len(running):
            break
        score = after[running, sim.S_PROGRESS] - ghost_mps * after[running, sim.S_TIME]
        keep = running[np.argsort(-score, kind="stable")[:width]]
        beam_states = after[keep]
        sequences = [[*sequences[row // n_macros], row % n_macros] for row in keep.tolist()]
        reach = float(beam_states[:, sim.S_PROGRESS].max())
        furthest, stalled = (reach, 0) if reach > furthest + 1e-6 else (furthest, stalled + 1)
        if stalled >= patience:
            break
        if best_time is not None and np.all(beam_states[:, sim.S_TIME] >= best_time):
            break
    return SearchResult(best_time, best_seq, expanded)


@njit(cache=True)
def _expand(
    states: np.ndarray,
    movements: np.ndarray,
    ticks: np.ndarray,
    offsets: np.ndarray,
    segments: np.ndarray,
    info: np.ndarray,
    car: np.ndarray,
    course: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every macro run from every state: after-states (rows state-major) and their statuses."""
    n_macros = len(offsets) - 1
    after = np.empty((states.shape[0] * n_macros, states.shape[1]))
    status = np.empty(states.shape[0] * n_macros, np.int64)
    for i in range(states.shape[0]):
        for k in range(n_macros):
            row = i * n_macros + k
            after[row] = states[i]
            result = sim.RUNNING
            for p in range(offsets[k], offsets[k + 1]):
                result, _ = sim.hold(after[row], movements[p, 0], movements[p, 1],
                                     movements[p, 2], ticks[p], segments, info, car, course)  # fmt: skip
                if result != sim.RUNNING:
                    break
            status[row] = result
    return after, status


def best_beam_search(
    env: Any,
    library: Any,
    *,
    width: int = 40,
    ghost_mps: Sequence[float] = (20.0, 25.0, 30.0),
    max_decisions: int = 200,
    max_time_s: float = 60.0,
) -> SearchResult | None:
    """The fastest finish of :func:`beam_search_section_time` over several ghost paces."""
    best: SearchResult | None = None
    expanded = 0
    for pace in ghost_mps:
        found = beam_search_section_time(
            env, library, width=width, ghost_mps=pace, max_decisions=max_decisions,
            max_time_s=max_time_s,
        )  # fmt: skip
        if found is None:
            return None
        expanded += found.expanded
        if found.section_time_s is not None and (
            best is None or found.section_time_s < best.section_time_s
        ):
            best = found
    if best is None:
        return SearchResult(None, [], expanded)
    return SearchResult(best.section_time_s, best.macros, expanded)
