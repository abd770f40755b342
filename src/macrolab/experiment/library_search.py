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
) -> SearchResult | None:
    """Best section time reachable with ``library`` on ``env``'s section (None if unsupported)."""
    base = env.unwrapped
    if not hasattr(base, "compiled_arrays"):
        return None
    from macrolab.simulators.track_driving import compiled as sim

    movements, ticks, offsets = library.packed()
    names = list(library.movement_names)
    try:
        order = [names.index(n) for n in ("steer", "accel", "brake")]
    except ValueError:
        return None
    movements = np.asarray(movements, dtype=np.float64)[:, order]
    segments, info, car, course = base.compiled_arrays()
    start = sim.new_state()
    sim.reset(start, segments, info, course, float(getattr(base, "start_lateral_m", 0.0)),
              float(getattr(base, "start_speed_mps", 0.0)), 0.0)  # fmt: skip
    n_macros = len(offsets) - 1

    def run(state: np.ndarray, k: int) -> tuple[np.ndarray, int]:
        state = state.copy()
        for p in range(offsets[k], offsets[k + 1]):
            status, _ = sim.hold(state, movements[p, 0], movements[p, 1], movements[p, 2],
                                 int(ticks[p]), segments, info, car, course)  # fmt: skip
            if status != sim.RUNNING:
                return state, int(status)
        return state, int(sim.RUNNING)

    beam: list[tuple[np.ndarray, list[int]]] = [(start, [])]
    best_time, best_seq, expanded = None, [], 0
    for _ in range(max_decisions):
        scored = []
        for state, sequence in beam:
            for k in range(n_macros):
                after, status = run(state, k)
                expanded += 1
                if status == sim.FINISHED:
                    finish = float(after[sim.S_FINISH_TIME])
                    if best_time is None or finish < best_time:
                        best_time, best_seq = finish, [*sequence, k]
                elif status == sim.RUNNING:
                    score = after[sim.S_PROGRESS] - ghost_mps * after[sim.S_TIME]
                    scored.append((score, after, [*sequence, k]))
        if not scored:
            break
        scored.sort(key=lambda item: -item[0])
        beam = [(after, sequence) for _, after, sequence in scored[:width]]
        if best_time is not None and all(a[sim.S_TIME] >= best_time for a, _ in beam):
            break
    return SearchResult(best_time, best_seq, expanded)


def best_beam_search(
    env: Any,
    library: Any,
    *,
    width: int = 40,
    ghost_mps: float | Sequence[float] = (20.0, 25.0, 30.0),
    max_decisions: int = 200,
) -> SearchResult | None:
    """The fastest finish of :func:`beam_search_section_time` over several ghost paces."""
    paces = (
        [float(ghost_mps)] if isinstance(ghost_mps, int | float) else [float(g) for g in ghost_mps]
    )
    best: SearchResult | None = None
    expanded = 0
    for pace in paces:
        found = beam_search_section_time(
            env, library, width=width, ghost_mps=pace, max_decisions=max_decisions
        )
        if found is None:
            return None
        expanded += found.expanded
        if found.section_time_s is not None and (
            best is None
            or best.section_time_s is None
            or found.section_time_s < best.section_time_s
        ):
            best = found
    if best is None:
        return SearchResult(None, [], expanded)
    return SearchResult(best.section_time_s, best.macros, expanded)
