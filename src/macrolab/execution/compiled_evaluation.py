"""The greedy evaluation on the compiled path: one numba episode, its per-tick path recorded.

Why: a job's 16 greedy evaluations ran through the Python ``env.step()`` path (about 1.3 s a
job) while training ran compiled. When training runs compiled (same simulator model,
discretiser grid, reward and learner), :func:`evaluate_compiled` gives what
:func:`macrolab.execution.evaluation.evaluate` gives, to the bit (the same draws from the same
generator, the same ticks, the same path columns; ``tests/execution/test_training.py`` checks
it), in milliseconds. It runs training's own episode kernel (``compiled._run_episode``) with
the :data:`~macrolab.execution.compiled.GREEDY` learner kind, which chooses on Q alone
(epsilon 0, no UCB bonus, ties broken by the generator) and updates nothing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.execution.compiled import (
    GREEDY,
    PATH_COLUMNS,
    Learning,
    Task,
    _run_episode,
    _scratch,
    pack,
)
from macrolab.execution.results import Evaluation
from macrolab.execution.setup import Setup, evaluation_rng, simulator_attr
from macrolab.simulators.track_driving import compiled as sim

announce()  # one line on stderr if this process compiles a kernel


@njit(cache=True)
def greedy_episode(
    rng: Any, task: Task, learning: Learning, path: np.ndarray, macros_out: np.ndarray
) -> tuple:
    """One greedy episode (``learning`` of the :data:`GREEDY` kind); fills ``path[t]`` (the
    state after tick t+1, :data:`PATH_COLUMNS`) and ``macros_out``; returns (ticks, decisions,
    return, status, section time)."""
    scratch = _scratch(learning, task.model)
    usage = np.zeros(learning.q.shape[1], np.int64)
    n_dec, tick = _run_episode(
        0.0, np.zeros(0, np.int64), task.model.start, rng, task, learning, scratch, usage, path
    )
    macros_out[:n_dec] = scratch.d_macro[:n_dec]
    t, ret, _, _, status = tick
    return t, n_dec, ret, status, scratch.car_state[sim.S_FINISH_TIME]


def evaluate_compiled(setup: Setup, episodes_done: int) -> Evaluation:
    """:func:`~macrolab.execution.evaluation.evaluate` on the compiled path (the setup must
    be one the compiled runner takes: ``compiled.unsupported_reason(setup)`` is None)."""
    task = pack(setup)
    tick_s = float(simulator_attr(setup.env, "tick_ms", 20)) / 1000.0
    learner = setup.learner
    # Q alone: no exploration, no UCB bonus (so the visits are never read), no first-visit
    # stamps (GREEDY learns nothing)
    learning = Learning(GREEDY, float(learner.gamma), 0.0, False, 0.0, False, learner.q,
                        learner.visits, np.zeros((0, 0), np.int64))  # fmt: skip
    capacity = int(setup.max_episode_ticks) + 1
    path = np.zeros((capacity, len(PATH_COLUMNS)))
    macros = np.zeros(capacity, np.int64)
    ticks, decisions, ret, status, finish_s = greedy_episode(
        evaluation_rng(setup.seed, episodes_done), task, learning, path, macros
    )
    columns = {name: path[:ticks, i].copy() for i, name in enumerate(PATH_COLUMNS)}
    finished = status == sim.FINISHED
    return Evaluation(
        episode=episodes_done,
        section_time_s=float(finish_s) if finished else math.nan,
        completed=bool(finished),
        off_track=bool(status == sim.OFF_TRACK),
        ret=float(ret),
        ticks=int(ticks),
        decisions=int(decisions),
        macros=[int(m) for m in macros[:decisions]],
        path={"time_s": np.arange(1, ticks + 1) * tick_s, **columns},
    )
