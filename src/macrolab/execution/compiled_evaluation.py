"""The greedy evaluation on the compiled path: one numba episode, its per-tick path recorded.

Why: a job's 16 greedy evaluations ran through the Python ``env.step()`` path (about 1.3 s a
job) while training ran compiled. When training runs compiled (same simulator model,
discretiser grid, reward and learner), :func:`evaluate_compiled` gives what
:func:`macrolab.execution.evaluation.evaluate` gives, to the bit (the same draws from the same
generator, the same ticks, the same path columns; ``tests/execution/test_training.py`` checks
it), in milliseconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.execution.compiled import (
    Grid,
    _choose,
    _contiguous,
    _state_code,
    _tiled_values,
    simulator_model,
)
from macrolab.execution.results import Evaluation
from macrolab.execution.setup import Setup, evaluation_rng, simulator_attr, tiling
from macrolab.simulators.track_driving import compiled as sim

announce()  # one line on stderr if this process compiles a kernel

#: columns of the path array the kernel fills, in this order (``time_s`` is added after)
PATH_COLUMNS = ("x", "y", "progress_m", "lateral_m", "speed_mps", "steer")


@njit(cache=True)
def _greedy_macro(
    q: np.ndarray, state: int, tilings: int, n_tile_states: int, tiled: np.ndarray, rng: Any
) -> int:
    """``TabularLearner.greedy``: the best macro on Q alone, ties broken by ``rng``."""
    no_visits = np.zeros((1, q.shape[1]), np.int64)
    if tilings == 1:
        return _choose(q, no_visits, state, 0.0, 0.0, rng)
    _tiled_values(q, state, tilings, n_tile_states, tiled)
    return _choose(tiled, no_visits, 0, 0.0, 0.0, rng)


@njit(cache=True)
def greedy_episode(
    rng: Any,
    movements: np.ndarray,
    primitive_ticks: np.ndarray,
    offsets: np.ndarray,
    grid: Grid,
    tilings: int,
    reward_parameters: np.ndarray,
    q: np.ndarray,
    model: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    n_features: int,
    max_ticks: int,
    path: np.ndarray,
    macros_out: np.ndarray,
) -> tuple[int, int, float, int, float]:
    """One greedy episode (the reward as in ``run_episodes``); fills ``path[t]`` (the state
    after tick t+1, :data:`PATH_COLUMNS`) and ``macros_out``; returns (ticks, decisions,
    return, status, section time)."""
    n_tile_states = grid.n_tile_states
    segments, track_info, car, course, start = model
    state_arr = np.zeros(sim.N_STATE)
    obs = np.zeros(n_features)
    tiled = np.zeros((1, q.shape[1]))
    time_cost, progress_weight, penalty, bonus, unfinished = reward_parameters[:5]
    timeout_penalty = reward_parameters[5]
    section_length = course[sim.C_SECTION_LENGTH]
    sim.reset(state_arr, segments, track_info, course, start[0], start[1], start[2])
    sim.observe(state_arr, segments, track_info, course, obs)
    state = _state_code(obs, grid)
    last_distance = state_arr[sim.S_PROGRESS]
    was_off = state_arr[sim.S_IS_OFF_TRACK] > 0.5
    ret, t, n_dec, status, ended = 0.0, 0, 0, sim.RUNNING, False
    while not ended:
        macro = _greedy_macro(q, state, tilings, n_tile_states, tiled, rng)
        macros_out[n_dec] = macro
        n_dec += 1
        for p in range(offsets[macro], offsets[macro + 1]):
            for _ in range(primitive_ticks[p]):
                status = sim.step_tick(state_arr, movements[p, 0], movements[p, 1],
                                       movements[p, 2], segments, track_info, car, course)  # fmt: skip
                path[t, 0] = state_arr[sim.S_X]
                path[t, 1] = state_arr[sim.S_Y]
                path[t, 2] = state_arr[sim.S_PROGRESS]
                path[t, 3] = state_arr[sim.S_LATERAL]
                path[t, 4] = sim.speed_of(state_arr)
                path[t, 5] = movements[p, 0]
                t += 1
                terminated = status == sim.FINISHED or status == sim.OFF_TRACK
                truncated = status == sim.TIMEOUT or (t >= max_ticks and not terminated)
                distance = state_arr[sim.S_PROGRESS]
                r = -time_cost + progress_weight * (distance - last_distance)
                last_distance = distance
                is_off = state_arr[sim.S_IS_OFF_TRACK] > 0.5
                if is_off and not was_off:  # once per excursion, on the tick it begins
                    r -= penalty
                was_off = is_off
                if status == sim.FINISHED:
                    r += bonus
                elif (terminated or truncated) and unfinished > 0.0:
                    r -= unfinished * (section_length - distance)
                if truncated and not terminated and not is_off:  # out of time
                    r -= timeout_penalty
                ret += r
                if terminated or truncated:
                    ended = True
                    break
            if ended:
                break
        if not ended:
            sim.observe(state_arr, segments, track_info, course, obs)
            state = _state_code(obs, grid)
    return t, n_dec, ret, status, state_arr[sim.S_FINISH_TIME]


def evaluate_compiled(setup: Setup, episodes_done: int) -> Evaluation:
    """:func:`~macrolab.execution.evaluation.evaluate` on the compiled path (the setup must
    be one the compiled runner takes: ``compiled.unsupported_reason(setup)`` is None)."""
    model = simulator_model(setup.env)
    tick_s = float(simulator_attr(setup.env, "tick_ms", 20)) / 1000.0
    index, edges, edge_offsets, strides = setup.discretiser.grid_arrays()  # type: ignore[attr-defined]
    tilings, cells = tiling(setup.discretiser)
    grid = Grid(_contiguous(index, np.int64), _contiguous(edges, np.float64),
                _contiguous(edge_offsets, np.int64), _contiguous(strides, np.int64),
                model["observation_low"], model["observation_high"], int(cells))  # fmt: skip
    capacity = int(setup.max_episode_ticks) + 1
    path = np.zeros((capacity, len(PATH_COLUMNS)))
    macros = np.zeros(capacity, np.int64)
    ticks, decisions, ret, status, finish_s = greedy_episode(
        evaluation_rng(setup.seed, episodes_done),
        np.ascontiguousarray(setup.macros.movements, dtype=np.float64),
        np.ascontiguousarray(setup.macros.ticks, dtype=np.int64),
        np.ascontiguousarray(setup.macros.offsets, dtype=np.int64),
        grid,
        tilings,
        setup.reward.compiled_parameters(),  # type: ignore[attr-defined]
        setup.learner.q,
        (model["segments"], model["track_info"], model["car"], model["course"], model["start"]),
        int(model["n_features"]),
        int(setup.max_episode_ticks),
        path,
        macros,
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
