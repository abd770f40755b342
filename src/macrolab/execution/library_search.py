"""What a macro library allows, independent of learning: searches over macro sequences.

The learner's section time mixes two things: how good the macros are and how well the learner
uses them. :func:`library_allows` separates the first: the faster finish of two searches, each
open-loop (a sequence, not a policy) and heuristic, so its time is one the library can drive, an
upper bound on the best it allows, not a proof of optimality (a learner can beat it).

:func:`beam_search_section_time`: from the section start it
runs every macro from each of the ``width`` most promising states, keeps the ``width`` best
(ranked by metres gained on a "ghost car" at ``ghost_mps``), drops those that left the track,
and returns the fastest finish found. The ghost's pace decides which states survive, and one
pace can prune every state that would have finished (a beam of 40 at 25 m/s finds nothing on
some libraries where 20 m/s finds 14.3 s), so :func:`best_beam_search` runs several paces and
keeps the fastest finish. Even three paces can all lose every finishing state: a beam keeps the
fastest states, and on some libraries all of them are too fast for the next bend.

:func:`cell_search_section_time` does not rank by pace: a best-first (A*) search on elapsed time
plus the remaining distance at the car's top speed, which keeps only the earliest state to reach
each cell of (progress, forward speed, lateral offset). Slow, safe states survive because they
are alone in their cells. It found a finish on every library tried, including those where the
beam found none, and up to 1 s faster ones on others; but its cells merge states the beam keeps
apart, and on the paper experiment's two libraries it is 0.13-0.15 s slower. Hence the faster
of the two (docs/experiment.md, "Two searches, not one").

Built-in simulator only (it needs the compiled step to copy states); others return None.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.simulators.track_driving import compiled as sim
from macrolab.simulators.track_driving.car import top_speed_mps

announce()  # one line on stderr if this process compiles a kernel


@dataclass(frozen=True)
class SearchResult:
    """The fastest finish found, the macro sequence that drives it, and which search found it."""

    section_time_s: float | None
    macros: list[int]
    expanded: int
    method: str = ""


@dataclass(frozen=True)
class _Problem:
    """A library packed for the compiled step, and the section's start state."""

    movements: np.ndarray
    ticks: np.ndarray
    offsets: np.ndarray
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # segments, info, car, course
    start: np.ndarray

    @property
    def n_macros(self) -> int:
        return len(self.offsets) - 1

    def expand(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _expand(states, self.movements, self.ticks, self.offsets, *self.arrays)


def _built_in(env: Any) -> Any:
    """The built-in simulator under ``env``'s wrappers, or None: only its states can be copied."""
    from macrolab.simulators.track_driving.env import TrackDrivingEnv

    base = env.unwrapped
    return base if isinstance(base, TrackDrivingEnv) else None


def _problem(env: Any, library: Any) -> _Problem | None:
    """The search problem, or None when the simulator cannot copy states (not the built-in one)."""
    base = _built_in(env)
    if base is None:
        return None
    movements, ticks, offsets = library.packed()
    names = list(library.movement_names)
    try:
        order = [names.index(n) for n in ("steer", "accel", "brake")]
    except ValueError:
        return None
    segments, info, car, course = base.compiled_arrays()
    start = sim.new_state()
    sim.reset(start, segments, info, course, float(base.start_lateral_m),
              float(base.start_speed_mps), 0.0, 0.0)  # fmt: skip
    return _Problem(
        movements=np.ascontiguousarray(np.asarray(movements, dtype=np.float64)[:, order]),
        ticks=np.asarray(ticks, dtype=np.int64),
        offsets=np.asarray(offsets, dtype=np.int64),
        arrays=(segments, info, car, course),
        start=start,
    )


def beam_search_section_time(
    env: Any,
    library: Any,
    *,
    width: int = 40,
    ghost_mps: float = 25.0,
    max_decisions: int = 200,
    max_time_s: float = 60.0,
    patience: int = 20,
    state_code: Callable[[np.ndarray], int] | None = None,
) -> SearchResult | None:
    """Best section time reachable with ``library`` on ``env``'s section (None if unsupported).

    States older than ``max_time_s`` (the learner's episode limit) are dropped, and the search
    stops when the furthest state has not got further for ``patience`` decisions: both bound it
    when no sequence finishes.

    ``state_code`` (a simulator state -> the learner's state, see :func:`learner_state_code`)
    keeps only sequences a policy over those states can drive: once a sequence has run a macro
    in a state, it runs the same macro whenever it is in that state again.
    """
    problem = _problem(env, library)
    if problem is None:
        return None
    n_macros = problem.n_macros
    beam_states = problem.start[None, :].copy()
    sequences: list[list[int]] = [[]]
    choices: list[dict[int, int]] = [{}]  # per sequence: state -> its macro (with state_code)
    best_time, best_seq, expanded = None, [], 0
    furthest, stalled = -np.inf, 0
    for _ in range(max_decisions):
        after, status = problem.expand(beam_states)
        expanded += len(status)
        codes: list[int] = []
        if state_code is not None:  # a macro other than the state's own is not a policy's
            codes = [state_code(state) for state in beam_states]
            allowed = np.ones(len(status), dtype=bool)
            for i, code in enumerate(codes):
                if code in choices[i]:
                    allowed[i * n_macros : (i + 1) * n_macros] = False
                    allowed[i * n_macros + choices[i][code]] = True
            status = np.where(allowed, status, sim.OFF_TRACK)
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
        rows = keep.tolist()
        if state_code is not None:
            choices = [{**choices[r // n_macros], codes[r // n_macros]: r % n_macros} for r in rows]
        sequences = [[*sequences[row // n_macros], row % n_macros] for row in rows]
        reach = float(beam_states[:, sim.S_PROGRESS].max())
        furthest, stalled = (reach, 0) if reach > furthest + 1e-6 else (furthest, stalled + 1)
        if stalled >= patience:
            break
        if best_time is not None and np.all(beam_states[:, sim.S_TIME] >= best_time):
            break
    return SearchResult(best_time, best_seq, expanded, f"beam {ghost_mps:g} m/s")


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
    state_code: Callable[[np.ndarray], int] | None = None,
) -> SearchResult | None:
    """The fastest finish of :func:`beam_search_section_time` over several ghost paces."""
    best: SearchResult | None = None
    expanded = 0
    for pace in ghost_mps:
        found = beam_search_section_time(
            env, library, width=width, ghost_mps=pace, max_decisions=max_decisions,
            max_time_s=max_time_s, state_code=state_code,
        )  # fmt: skip
        if found is None:
            return None
        expanded += found.expanded
        if found.section_time_s is not None and (
            best is None or found.section_time_s < best.section_time_s
        ):
            best = found
    if best is None:
        return SearchResult(None, [], expanded, "beam")
    return SearchResult(best.section_time_s, best.macros, expanded, best.method)


def cell_search_section_time(
    env: Any,
    library: Any,
    *,
    cell: Sequence[float] = (8.0, 4.0, 4.0),
    max_time_s: float = 60.0,
    max_expansions: int = 50_000,
) -> SearchResult | None:
    """Best section time of a best-first search with one state per cell (None if unsupported).

    ``cell`` is the cell size as (progress m, forward speed m/s, lateral offset m). States are
    expanded in order of elapsed time plus the remaining distance at the car's top speed (never
    more than the time still needed, so the search stops once no state left can beat the best
    finish); a state reaching a cell no earlier than one before it is dropped. ``max_expansions``
    (states expanded) bounds the work when cells are small; ``expanded`` counts macro runs, as
    the beam's does.
    """
    problem = _problem(env, library)
    if problem is None:
        return None
    base = env.unwrapped
    length = float(base.section_length_m)
    top = float(top_speed_mps(base.car))
    size = np.asarray(cell, dtype=np.float64)
    columns = [sim.S_PROGRESS, sim.S_VX, sim.S_LATERAL]

    def bound(states: np.ndarray) -> np.ndarray:
        remaining = np.maximum(length - states[:, sim.S_PROGRESS], 0.0)
        return states[:, sim.S_TIME] + remaining / top

    earliest: dict[tuple[int, ...], float] = {}
    frontier: list[tuple[float, int]] = [(float(bound(problem.start[None, :])[0]), 0)]
    states, sequences = [problem.start], [[]]
    best_time, best_seq, expanded = None, [], 0
    for _ in range(max_expansions):
        if not frontier:
            break
        estimate, index = heapq.heappop(frontier)  # ties: the state found first
        if best_time is not None and estimate >= best_time:
            break
        after, status = problem.expand(states[index][None, :])
        expanded += len(status)
        finished = np.flatnonzero(status == sim.FINISHED)
        if len(finished):
            first = int(finished[np.argmin(after[finished, sim.S_FINISH_TIME])])
            if best_time is None or after[first, sim.S_FINISH_TIME] < best_time:
                best_time = float(after[first, sim.S_FINISH_TIME])
                best_seq = [*sequences[index], first]
        running = np.flatnonzero((status == sim.RUNNING) & (after[:, sim.S_TIME] < max_time_s))
        cells = np.floor(after[running][:, columns] / size).astype(np.int64)
        estimates = bound(after[running])
        rows = zip(running.tolist(), map(tuple, cells.tolist()), estimates.tolist(), strict=True)
        for row, key, f in rows:
            arrival = float(after[row, sim.S_TIME])
            if earliest.get(key, np.inf) <= arrival:
                continue
            earliest[key] = arrival
            states.append(after[row].copy())
            sequences.append([*sequences[index], row])
            heapq.heappush(frontier, (f, len(states) - 1))
    return SearchResult(best_time, best_seq, expanded, "cells")


def learner_state_code(env: Any, discretiser: Any) -> Callable[[np.ndarray], int] | None:
    """A compiled simulator state -> the state code ``discretiser`` gives its observation.

    The observation is the one the env returns there (float32, clipped to its space), so the
    code is the one the learner sees. None when the simulator is not the built-in one.
    """
    base = _built_in(env)
    if base is None:
        return None
    segments, info, _, course = base.compiled_arrays()
    space = base.observation_space
    observation = np.empty(space.shape[0])

    def code(state: np.ndarray) -> int:
        sim.observe(state, segments, info, course, observation)
        return int(discretiser(np.clip(observation.astype(np.float32), space.low, space.high)))

    return code


def library_allows(
    env: Any,
    library: Any,
    *,
    width: int = 40,
    ghost_mps: Sequence[float] = (20.0, 25.0, 30.0),
    cell: Sequence[float] | None = (8.0, 4.0, 4.0),
    max_time_s: float = 60.0,
) -> SearchResult | None:
    """The faster finish of :func:`best_beam_search` and :func:`cell_search_section_time`.

    ``cell=None`` runs the beam search only. None when the simulator is not supported.
    """
    beam = best_beam_search(env, library, width=width, ghost_mps=ghost_mps, max_time_s=max_time_s)
    if beam is None or cell is None:
        return beam
    cells = cell_search_section_time(env, library, cell=cell, max_time_s=max_time_s)
    if cells is None:
        return beam
    expanded = beam.expanded + cells.expanded
    found = [r for r in (beam, cells) if r.section_time_s is not None]
    if not found:
        return SearchResult(None, [], expanded, "beam and cells")
    best = min(found, key=lambda r: r.section_time_s)  # the beam's on a tie
    return SearchResult(best.section_time_s, best.macros, expanded, best.method)
