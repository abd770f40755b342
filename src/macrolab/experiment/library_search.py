"""What a macro library allows, independent of learning: a beam search over macro sequences.

The learner's section time mixes two things: how good the macros are and how well the learner
uses them. :func:`beam_search_section_time` separates the first: from the section start it
runs every macro from each of the ``width`` most promising states, keeps the ``width`` best
(ranked by metres gained on a "ghost car" at ``ghost_mps``), drops those that left the track,
and returns the fastest finish found. It is open-loop (a sequence, not a policy) and a lower
bound search, not a proof of optimality; a wider beam finds the same or better.

Built-in simulator only (it needs the compiled step to copy states); others return None.
"""

from __future__ import annotations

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
