"""Compiled fast path (numba): executor + learner + built-in simulator, no Python per tick.

:func:`run_episodes` is the generic executor (:mod:`macrolab.execution.executor`), the grid
discretiser (one grid or several offset tilings), the ``SectionTimeReward`` formula and both
learners (Monte Carlo every/first visit, constant step; SMDP Q-learning; epsilon-greedy, UCB1 or
one explored state per episode) as numba code over the built-in simulator's compiled step
(:mod:`macrolab.simulators.track_driving.compiled`), one small kernel per part:
:func:`_next_macro` (the learner's choice), :func:`_run_macro` (the executor and the reward, tick
by tick, and the path when one is recorded), :func:`_q_update` (SMDP Q-learning, after each
decision), :func:`_mc_backup` (Monte Carlo, after each episode), both through
:func:`_move_towards` (the update they share), :func:`_run_episode` and the block loop
:func:`run_episodes`. The greedy evaluation (:mod:`macrolab.execution.compiled_evaluation`)
runs the same :func:`_run_episode` with the :data:`GREEDY` kind, which learns nothing. Their
arrays travel in a few named tuples (:class:`Task`: :class:`MacroArrays`, :class:`Grid`, the
reward, :class:`Model`; :class:`Learning`, :class:`Outputs`). Python runs once per block of
episodes (progress bar, callbacks, checkpoints, Ctrl-C), never per tick or per decision.

One meaning on both paths: the same ticks per primitive, the same cut at episode end, the same
per-tick reward in the same floating-point order, the same learner updates, and the same random
draws: the training ``numpy.random.Generator`` is passed into numba, which draws from the same
bit generator with the same ``random()`` doubles and advances its state in place. With a
noise-free simulator the two paths therefore produce identical Q-tables, curves and evaluations
for the same seed (``tests/execution/test_paths_agree.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.execution.discretisers import GridDiscretiser
from macrolab.execution.learners import MONTE_CARLO, Q_LEARNING, TabularLearner
from macrolab.execution.rewards import SectionTimeReward
from macrolab.simulators.base import StartPose
from macrolab.simulators.track_driving import compiled as sim

announce()  # one line on stderr if this process compiles a kernel

#: The learner kind code of the greedy evaluation: choose on Q alone, learn nothing
#: (:mod:`macrolab.execution.compiled_evaluation`; training's codes are MONTE_CARLO, Q_LEARNING).
GREEDY = -1

#: Episode outcome codes in :attr:`Outputs.status`.
ENDED_FINISHED = 1
ENDED_OFF_TRACK = 2
ENDED_TRUNCATED = 3


def simulator_model(env: Any) -> dict[str, Any]:
    """The built-in simulator's arrays and start pose, as the compiled loop needs them."""
    base = env.unwrapped
    segments, track_info, car, course = base.compiled_arrays()
    return {
        "segments": segments,
        "track_info": track_info,
        "car": car,
        "course": course,
        # reset(lateral_m, speed_mps, heading_offset_rad, progress_m), as the Env's
        # noise-free reset
        "start": np.array(
            [base.start_lateral_m, max(base.start_speed_mps, 0.0), 0.0, 0.0], dtype=np.float64
        ),
        "n_features": len(base.feature_names),
        # the Env rounds observations to float32 and clips them to its observation space
        "observation_low": np.asarray(base.observation_space.low, dtype=np.float64),
        "observation_high": np.asarray(base.observation_space.high, dtype=np.float64),
    }


def overridden_method(component: Any) -> str | None:
    """The first method a subclass from outside macrolab overrides on a built-in component.

    The compiled path runs the built-in's maths from its ``compiled_parameters()``, so a plugin
    subclass that overrides behaviour (``__call__``, ``end_episode``, ...) must run on the generic
    path, where its own methods are called; one that only changes ``__init__`` still compiles.
    """
    mro = type(component).__mro__
    builtin = next((c for c in mro if c.__module__.startswith("macrolab.")), None)
    if builtin is None:  # not a built-in at all: the type checks below decide
        return None
    watched = {
        name
        for name in dir(builtin)
        if callable(getattr(builtin, name, None))
        and (name == "__call__" or not name.startswith("_"))
        and name != "compiled_parameters"
    }
    for cls in mro[: mro.index(builtin)]:
        for name in cls.__dict__:
            if name in watched:
                return f"{cls.__name__}.{name}"
    return None


def unsupported_reason(setup: Any) -> str | None:
    """Why the compiled path cannot run this setup, or None when it can."""
    from macrolab.simulators.track_driving.env import TrackDrivingEnv

    for component in (setup.discretiser, setup.reward, setup.learner):
        method = overridden_method(component)
        if method is not None:
            return f"{method} overrides a built-in method (the compiled path runs the built-in's)"

    base = setup.env.unwrapped
    if not isinstance(base, TrackDrivingEnv):
        return f"the simulator {type(base).__name__} has no compiled model (only track_driving has)"
    from macrolab.simulators.noise import noise_wrappers

    noisy = noise_wrappers(setup.env)  # start, action, observation noise
    if noisy:
        kind = noisy[0].removesuffix("_std").replace("_", " ")
        return f"the simulator is configured with {kind} (the compiled path is noise-free)"
    if not isinstance(setup.discretiser, GridDiscretiser):
        return f"the discretiser {type(setup.discretiser).__name__} is not a grid"
    if not isinstance(setup.reward, SectionTimeReward):
        return f"the reward {type(setup.reward).__name__} has no compiled form"
    learner = setup.learner
    if not isinstance(learner, TabularLearner):
        return f"the learner {type(learner).__name__} has no compiled form"
    try:
        kind_code = learner.compiled_parameters()[0]
    except NotImplementedError:
        return f"the learner {type(learner).__name__} has no compiled form"
    if kind_code not in (MONTE_CARLO, Q_LEARNING):
        return f"the learner kind {kind_code} is not compiled"
    if tuple(setup.macros.movement_names) != ("steer", "accel", "brake"):
        return "the compiled step takes [steer, accel, brake]"
    return None


class MacroArrays(NamedTuple):
    """The macro library packed for numba: macro ``b`` is rows ``offsets[b]:offsets[b + 1]``."""

    movements: np.ndarray  # float64[n_primitives, 3]: steer, accel, brake
    primitive_ticks: np.ndarray  # int64[n_primitives]: ticks each primitive is held
    offsets: np.ndarray  # int64[n_macros + 1]


class Grid(NamedTuple):
    """The grid discretiser: one row of ``edges`` per tiling (:meth:`GridDiscretiser.grid_arrays`).

    ``obs_low`` and ``obs_high`` are the Env's observation space, which clips what it reports.
    """

    feature_index: np.ndarray  # int64[n_grid_features]: observation column of each feature
    edges: np.ndarray  # float64[tilings, n_edges]: each feature's inner bin edges, concatenated
    edge_offsets: np.ndarray  # int64[n_grid_features + 1]
    strides: np.ndarray  # int64[n_grid_features]
    obs_low: np.ndarray
    obs_high: np.ndarray
    n_tile_states: int  # cells of one tiling


class Learning(NamedTuple):
    """The learner: its kind code (:data:`MONTE_CARLO`, :data:`Q_LEARNING`), settings, tables.

    ``q``, ``visits`` and ``visit_stamp`` (the last episode that visited a pair, for first-visit
    Monte Carlo) are updated in place.
    """

    kind: int
    gamma: float
    alpha: float  # Q-learning's step; Monte Carlo's constant step (0: the plain average)
    first_visit: bool
    ucb_c: float
    one_state_per_episode: bool
    q: np.ndarray
    visits: np.ndarray
    visit_stamp: np.ndarray


class Model(NamedTuple):
    """The built-in simulator's arrays (:func:`simulator_model`) and the episode's tick limit."""

    segments: np.ndarray
    track_info: np.ndarray
    car: np.ndarray
    course: np.ndarray
    start: np.ndarray  # reset(lateral_m, speed_mps, heading_offset_rad, progress_m): the line
    n_features: int
    max_ticks: int


class Task(NamedTuple):
    """What an episode runs, the same for every episode: the macros, the grid, the reward
    (:meth:`SectionTimeReward.compiled_parameters`: time cost per tick, progress per m,
    off-track penalty, finish bonus, cost per unfinished m) and the simulator."""

    macros: MacroArrays
    grid: Grid
    reward_parameters: np.ndarray
    model: Model


#: Columns of the per-tick path :func:`_run_macro` records, in this order: the car after the
#: tick and the steer it was given (the evaluation adds ``time_s``).
PATH_COLUMNS = ("x", "y", "progress_m", "lateral_m", "speed_mps", "steer")


class Outputs(NamedTuple):
    """One entry per episode of the block, written by :func:`run_episodes`."""

    ret: np.ndarray  # float64: undiscounted return
    section_time: np.ndarray  # float64: section time (s), NaN unless finished
    status: np.ndarray  # int64: ENDED_*
    decisions: np.ndarray  # int64
    ticks: np.ndarray  # int64
    usage: np.ndarray  # int64[episodes, n_macros]: decisions per macro


class _Scratch(NamedTuple):
    """Buffers reused by every episode of a block: the car, its observation, the decisions."""

    car_state: np.ndarray
    obs: np.ndarray
    d_state: np.ndarray
    d_macro: np.ndarray
    d_reward: np.ndarray
    d_ticks: np.ndarray
    first_flag: np.ndarray
    episode_choice: np.ndarray  # one_state_per_episode: the macro each grid cell keeps, or -1
    tiled: np.ndarray  # Q(state, .) over several tilings
    no_visits: np.ndarray  # UCB needs a single grid


@njit(cache=True)
def _state_index(obs: np.ndarray, grid: Grid, t: int) -> int:
    """The cell of tiling ``t`` for a float64 observation, rounded and clipped as the Env
    reports it."""
    feature_index, edge_offsets, strides = grid.feature_index, grid.edge_offsets, grid.strides
    obs_low, obs_high = grid.obs_low, grid.obs_high
    edges = grid.edges[t]
    state = 0
    for f in range(len(feature_index)):
        column = feature_index[f]
        value = np.float64(np.float32(obs[column]))
        value = min(max(value, obs_low[column]), obs_high[column])
        b = 0
        for j in range(edge_offsets[f], edge_offsets[f + 1]):
            if edges[j] <= value:
                b += 1
        state += b * strides[f]
    return state


@njit(cache=True)
def _state_code(obs: np.ndarray, grid: Grid) -> int:
    """The state code of :meth:`GridDiscretiser.__call__`: ``sum_t cell_t n^t`` over the tilings."""
    code = 0
    for t in range(grid.edges.shape[0] - 1, -1, -1):
        code = code * grid.n_tile_states + _state_index(obs, grid, t)
    return code


@njit(cache=True)
def _tile_row(code: int, t: int, n_tile_states: int) -> int:
    """Row of tiling ``t`` for ``code`` (:meth:`TabularLearner.rows`)."""
    divisor = 1
    for _ in range(t):
        divisor *= n_tile_states
    return t * n_tile_states + (code // divisor) % n_tile_states


@njit(cache=True)
def _tiled_values(
    q: np.ndarray, code: int, tilings: int, n_tile_states: int, out: np.ndarray
) -> None:
    """``out[0] = Q(code, .)``, the mean of the tilings' rows summed in tiling order
    (:meth:`TabularLearner.values`)."""
    for t in range(tilings):
        row = _tile_row(code, t, n_tile_states)
        for b in range(q.shape[1]):
            if t == 0:
                out[0, b] = q[row, b]
            else:
                out[0, b] += q[row, b]
    for b in range(q.shape[1]):
        out[0, b] = out[0, b] / tilings


@njit(cache=True)
def _score(
    q: np.ndarray, visits: np.ndarray, state: int, b: int, ucb_c: float, log_total: float
) -> float:
    """Q, or the UCB1 score of :func:`macrolab.execution.learners.ucb_scores` (same arithmetic)."""
    if ucb_c <= 0.0:
        return q[state, b]
    if visits[state, b] == 0:
        return np.inf
    return q[state, b] + ucb_c * math.sqrt(log_total / float(visits[state, b]))


@njit(cache=True)
def _choose(
    q: np.ndarray, visits: np.ndarray, state: int, epsilon: float, ucb_c: float, rng: Any
) -> int:
    """Mirror of :func:`macrolab.execution.learners.choose_macro` (same draws, same order)."""
    n = q.shape[1]
    if epsilon > 0.0 and rng.random() < epsilon:
        return min(int(rng.random() * n), n - 1)
    log_total = 0.0
    if ucb_c > 0.0:
        total = 0
        for b in range(n):
            total += visits[state, b]
        if total > 1:
            log_total = math.log(float(total))
    best = _score(q, visits, state, 0, ucb_c, log_total)
    for b in range(1, n):
        value = _score(q, visits, state, b, ucb_c, log_total)
        if value > best:
            best = value
    ties = 0
    last = 0
    for b in range(n):
        if _score(q, visits, state, b, ucb_c, log_total) == best:
            ties += 1
            last = b
    if ties == 1:
        return last
    pick = min(int(rng.random() * ties), ties - 1)
    for b in range(n):
        if _score(q, visits, state, b, ucb_c, log_total) == best:
            if pick == 0:
                return b
            pick -= 1
    return last


@njit(cache=True)
def _row_max(q: np.ndarray, state: int) -> float:
    best = q[state, 0]
    for b in range(1, q.shape[1]):
        if q[state, b] > best:
            best = q[state, b]
    return best


@njit(cache=True)
def _next_macro(
    state: int,
    n_dec: int,
    epsilon: float,
    guide: np.ndarray,
    grid: Grid,
    learning: Learning,
    scratch: _Scratch,
    deviated: bool,
    rng: Any,
) -> tuple:
    """``(macro, deviated)``: the guide's next macro in a guided episode (an empty ``guide``
    otherwise), else the mirror of :meth:`TabularLearner.choose` (same draws, same order)."""
    one_state = learning.one_state_per_episode
    key = state % grid.n_tile_states  # one_state_per_episode: the first grid's cell
    if n_dec < len(guide):
        return guide[n_dec], deviated
    if one_state and scratch.episode_choice[key] >= 0:
        return scratch.episode_choice[key], deviated
    n_macros = learning.q.shape[1]
    if one_state and not deviated and epsilon > 0.0 and rng.random() < epsilon:
        macro = min(int(rng.random() * n_macros), n_macros - 1)
        scratch.episode_choice[key] = macro
        return macro, True
    explore = 0.0 if one_state else epsilon
    if grid.edges.shape[0] == 1:
        macro = _choose(learning.q, learning.visits, state, explore, learning.ucb_c, rng)
    else:  # Q(state, .) is the tilings' mean
        _tiled_values(learning.q, state, grid.edges.shape[0], grid.n_tile_states, scratch.tiled)
        macro = _choose(scratch.tiled, scratch.no_visits, 0, explore, 0.0, rng)
    if one_state:
        scratch.episode_choice[key] = macro
    return macro, deviated


@njit(cache=True)
def _record(path: np.ndarray, t: int, car_state: np.ndarray, steer: float) -> None:
    """Row ``t`` of the path: the car after tick ``t + 1`` (:data:`PATH_COLUMNS`)."""
    path[t, 0] = car_state[sim.S_X]
    path[t, 1] = car_state[sim.S_Y]
    path[t, 2] = car_state[sim.S_PROGRESS]
    path[t, 3] = car_state[sim.S_LATERAL]
    path[t, 4] = sim.speed_of(car_state)
    path[t, 5] = steer


@njit(cache=True)
def _run_macro(
    macro: int,
    task: Task,
    gamma: float,
    car_state: np.ndarray,
    tick: tuple,
    path: np.ndarray | None,
) -> tuple:
    """Hold each primitive of ``macro`` for its ticks until the episode ends (the executor),
    with the ``SectionTimeReward`` of every tick; each tick's row of ``path`` is recorded
    unless ``path`` is None (numba then compiles the recording out: training's loop keeps
    its speed).

    ``tick`` is the episode so far, ``(t, ret, last_distance, was_off, status)``; returns
    ``(macro_reward, tau, ended, tick)`` with ``macro_reward`` discounted by ``gamma`` per tick.
    """
    t, ret, last_distance, was_off, status = tick
    # the tuples' fields as locals once, not read in the loops (numba counts references)
    model, reward_parameters = task.model, task.reward_parameters
    segments, track_info, car, course = model.segments, model.track_info, model.car, model.course
    movements, primitive_ticks = task.macros.movements, task.macros.primitive_ticks
    max_ticks = model.max_ticks
    time_cost, progress_weight = reward_parameters[0], reward_parameters[1]
    penalty, bonus, unfinished = reward_parameters[2], reward_parameters[3], reward_parameters[4]
    timeout_penalty = reward_parameters[5]
    section_length = course[sim.C_SECTION_LENGTH]
    macro_reward = 0.0
    discount = 1.0
    tau = 0
    for p in range(task.macros.offsets[macro], task.macros.offsets[macro + 1]):
        steer, accel, brake = movements[p, 0], movements[p, 1], movements[p, 2]
        for _ in range(primitive_ticks[p]):
            status = sim.step_tick(
                car_state, steer, accel, brake, segments, track_info, car, course
            )
            if path is not None:
                _record(path, t, car_state, steer)
            t += 1
            terminated = status == sim.FINISHED or status == sim.OFF_TRACK
            truncated = status == sim.TIMEOUT or (t >= max_ticks and not terminated)
            distance = car_state[sim.S_PROGRESS]
            r = -time_cost + progress_weight * (distance - last_distance)
            last_distance = distance
            is_off = car_state[sim.S_IS_OFF_TRACK] > 0.5
            if is_off and not was_off:  # once per excursion, on the tick it begins
                r -= penalty
            was_off = is_off
            if status == sim.FINISHED:
                r += bonus
            elif (terminated or truncated) and unfinished > 0.0:
                r -= unfinished * (section_length - distance)
            if truncated and not terminated and not is_off:  # out of time
                r -= timeout_penalty
            macro_reward += discount * r
            discount *= gamma
            ret += r
            tau += 1
            if terminated or truncated:
                return macro_reward, tau, True, (t, ret, last_distance, was_off, status)
    return macro_reward, tau, False, (t, ret, last_distance, was_off, status)


@njit(cache=True)
def _move_towards(learning: Learning, grid: Grid, state: int, macro: int, target: float) -> None:
    """The update both learners share (:meth:`TabularLearner.move_towards`): each tiling's
    entry of (``state``, ``macro``) counts the visit and moves towards ``target`` by the
    learner's own step (:func:`_increment`)."""
    q, visits = learning.q, learning.visits
    for tile in range(grid.edges.shape[0]):
        row = _tile_row(state, tile, grid.n_tile_states)
        visits[row, macro] += 1
        q[row, macro] += _increment(learning, target - q[row, macro], visits[row, macro])


@njit(cache=True)
def _increment(learning: Learning, error: float, n: int) -> float:
    """The learner's step towards its target, ``error`` away, at the ``n``-th visit: SMDP
    Q-learning's ``alpha error``; Monte Carlo's ``error / n`` (Eq. 8, the plain average), or
    its constant ``alpha error`` once ``1/n`` is below alpha (:meth:`MonteCarlo.increment`)."""
    alpha = learning.alpha
    if learning.kind == Q_LEARNING:
        return alpha * error
    if alpha * n > 1.0:  # constant step once 1/N is below it
        return alpha * error
    return error / n  # Eq. 8: the plain average of every return so far


@njit(cache=True)
def _q_update(learning: Learning, grid: Grid, scratch: _Scratch, decision: tuple) -> None:
    """SMDP Q-learning's online update (:meth:`SMDPQLearning.observe`): every tiling's entry
    moves towards ``R + gamma^tau max_b' Q(s', b')`` (no bootstrap from a terminal state).

    ``decision`` is ``(state, macro, reward, tau, next_state, terminal)``.
    """
    state, macro, reward, tau, next_state, terminal = decision
    tilings = grid.edges.shape[0]
    target = reward
    if not terminal:
        if tilings == 1:
            best_next = _row_max(learning.q, next_state)
        else:
            _tiled_values(learning.q, next_state, tilings, grid.n_tile_states, scratch.tiled)
            best_next = _row_max(scratch.tiled, 0)
        target += math.pow(learning.gamma, float(tau)) * best_next
    _move_towards(learning, grid, state, macro, target)


@njit(cache=True)
def _mc_backup(learning: Learning, grid: Grid, scratch: _Scratch, n_dec: int, stamp: int) -> None:
    """Monte Carlo's update at the episode's end (:meth:`MonteCarlo.end_episode`), walking its
    ``n_dec`` decisions backwards; ``stamp`` (the episode number) marks first visits."""
    d_state, d_macro = scratch.d_state, scratch.d_macro
    d_reward, d_ticks, first_flag = scratch.d_reward, scratch.d_ticks, scratch.first_flag
    first_visit, visit_stamp = learning.first_visit, learning.visit_stamp
    if first_visit:
        for j in range(n_dec):
            s = d_state[j]
            b = d_macro[j]
            first_flag[j] = visit_stamp[s, b] != stamp
            visit_stamp[s, b] = stamp
    g = 0.0
    for j in range(n_dec - 1, -1, -1):
        g = d_reward[j] + math.pow(learning.gamma, float(d_ticks[j])) * g
        if first_visit and not first_flag[j]:
            continue
        _move_towards(learning, grid, d_state[j], d_macro[j], g)


@njit(cache=True)
def _observe_state(model: Model, grid: Grid, scratch: _Scratch) -> int:
    """The learner's state where the car is now."""
    sim.observe(scratch.car_state, model.segments, model.track_info, model.course, scratch.obs)
    return _state_code(scratch.obs, grid)


@njit(cache=True)
def _run_episode(
    epsilon: float,
    guide: np.ndarray,
    start: np.ndarray,
    rng: Any,
    task: Task,
    learning: Learning,
    scratch: _Scratch,
    usage: np.ndarray,
    path: np.ndarray | None,
) -> tuple:
    """One episode from ``start`` (:attr:`Model.start`'s layout: the line, or an exploring
    start), learning as it goes (the :data:`GREEDY` kind: not); drives ``guide`` first (empty:
    none) and records ``path`` (None: none). Returns ``(decisions, tick)``, ``tick`` as in
    :func:`_run_macro`; the decisions are in ``scratch``."""
    car_state, model, grid = scratch.car_state, task.model, task.grid
    sim.reset(car_state, model.segments, model.track_info, model.course, start[0], start[1],
              start[2], start[3])  # fmt: skip
    state = _observe_state(model, grid, scratch)
    tick = (0, 0.0, car_state[sim.S_PROGRESS], car_state[sim.S_IS_OFF_TRACK] > 0.5, sim.RUNNING)
    n_dec = 0
    deviated = False
    while True:
        macro, deviated = _next_macro(
            state, n_dec, epsilon, guide, grid, learning, scratch, deviated, rng
        )
        usage[macro] += 1
        macro_reward, tau, ended, tick = _run_macro(
            macro, task, learning.gamma, car_state, tick, path
        )
        next_state = _observe_state(model, grid, scratch)
        terminal = tick[4] == sim.FINISHED or tick[4] == sim.OFF_TRACK
        scratch.d_state[n_dec] = state
        scratch.d_macro[n_dec] = macro
        scratch.d_reward[n_dec] = macro_reward
        scratch.d_ticks[n_dec] = tau
        n_dec += 1
        if learning.kind == Q_LEARNING:  # online, after every decision
            _q_update(learning, grid, scratch, (state, macro, macro_reward, tau, next_state,
                                                terminal))  # fmt: skip
        if ended:
            return n_dec, tick
        state = next_state


@njit(cache=True)
def _scratch(learning: Learning, model: Model) -> _Scratch:
    """Buffers for one block: an episode makes at most one decision per tick."""
    capacity = model.max_ticks + 1
    n_states, n_macros = learning.q.shape
    return _Scratch(
        np.zeros(sim.N_STATE),
        np.zeros(model.n_features),
        np.zeros(capacity, np.int64),
        np.zeros(capacity, np.int64),
        np.zeros(capacity),
        np.zeros(capacity, np.int64),
        np.zeros(capacity, np.bool_),
        np.full(n_states, -1, np.int64),
        np.zeros((1, n_macros)),
        np.zeros((1, n_macros), np.int64),
    )


@njit(cache=True)
def run_episodes(
    first_episode: int,
    epsilons: np.ndarray,
    guided: np.ndarray,
    guide: np.ndarray,
    starts: np.ndarray,
    rng: Any,
    task: Task,
    learning: Learning,
    out: Outputs,
) -> int:
    """Train ``len(epsilons)`` episodes in place (Q, visits, rng, ``out``); return ticks run.

    Episode ``i`` explores with ``epsilons[i]``, starts at ``starts[i]`` (:attr:`Model.start`'s
    layout); ``guided[i]`` makes it drive ``guide`` first.
    """
    scratch = _scratch(learning, task.model)
    no_guide = np.zeros(0, np.int64)
    n_tile_states = task.grid.n_tile_states
    total_ticks = 0
    for i in range(len(epsilons)):
        n_dec, tick = _run_episode(epsilons[i], guide if guided[i] else no_guide, starts[i], rng,
                                   task, learning, scratch, out.usage[i], None)  # fmt: skip
        if learning.kind == MONTE_CARLO:  # backwards over the episode
            _mc_backup(learning, task.grid, scratch, n_dec, first_episode + i)
        if learning.one_state_per_episode:
            for j in range(n_dec):
                scratch.episode_choice[scratch.d_state[j] % n_tile_states] = -1
        t, ret, _, _, status = tick
        out.ret[i] = ret
        out.decisions[i] = n_dec
        out.ticks[i] = t
        out.status[i] = _ended(status)
        finished = status == sim.FINISHED
        out.section_time[i] = scratch.car_state[sim.S_FINISH_TIME] if finished else np.nan
        total_ticks += t
    return total_ticks


@njit(cache=True)
def _ended(status: int) -> int:
    """The ENDED_* code of an episode that stopped with the simulator's ``status``."""
    if status == sim.FINISHED:
        return ENDED_FINISHED
    if status == sim.OFF_TRACK:
        return ENDED_OFF_TRACK
    return ENDED_TRUNCATED


def _contiguous(array: Any, dtype: Any) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=dtype)


def pack(setup: Any) -> Task:
    """The setup's macros, grid discretiser, reward and simulator as the compiled loop takes
    them (a setup :func:`unsupported_reason` accepts)."""
    model = simulator_model(setup.env)
    macros = setup.macros
    discretiser = setup.discretiser  # a GridDiscretiser
    index, edges, edge_offsets, strides = discretiser.grid_arrays()
    return Task(
        MacroArrays(
            _contiguous(macros.movements, np.float64),
            _contiguous(macros.ticks, np.int64),
            _contiguous(macros.offsets, np.int64),
        ),
        Grid(
            _contiguous(index, np.int64),
            _contiguous(edges, np.float64),
            _contiguous(edge_offsets, np.int64),
            _contiguous(strides, np.int64),
            model["observation_low"],
            model["observation_high"],
            int(discretiser.n_tile_states),
        ),
        _contiguous(setup.reward.compiled_parameters(), np.float64),
        Model(
            model["segments"],
            model["track_info"],
            model["car"],
            model["course"],
            model["start"],
            int(model["n_features"]),
            int(setup.max_episode_ticks),
        ),
    )


class CompiledRunner:
    """Runs training episodes in blocks through :func:`run_episodes`."""

    name = "compiled"

    def __init__(self, setup: Any) -> None:
        self.setup = setup
        self.block_episodes = setup.settings.block_episodes
        self.task = pack(setup)
        learner = setup.learner  # a TabularLearner (unsupported_reason)
        kind, gamma, alpha, first_visit = learner.compiled_parameters()
        self.learner_settings = (
            int(kind),
            float(gamma),
            float(alpha),
            bool(first_visit),
            float(learner.ucb_c),
            learner.exploration == "one_state_per_episode",
        )
        self.visit_stamp = np.full(learner.q.shape, -1, dtype=np.int64)  # no pair visited yet
        guide = setup.guide if setup.guide is not None else np.zeros(0, dtype=np.int64)
        self.guide = _contiguous(guide, np.int64)

    def run(
        self,
        first: int,
        count: int,
        epsilons: np.ndarray,
        rng: np.random.Generator,
        curves: Any,
        guided: np.ndarray,
        starts: Sequence[StartPose | None],
    ) -> int:
        """Train episodes ``first .. first + count - 1`` and write their curves; return ticks."""
        learner = self.setup.learner
        rows = np.tile(self.task.model.start, (count, 1))  # the line, but exploring starts
        for i, pose in enumerate(starts):
            if pose is not None:
                rows[i] = (pose.lateral_m, pose.speed_mps, pose.heading_rad, pose.progress_m)
        out = Outputs(
            np.zeros(count),
            np.full(count, np.nan),
            np.zeros(count, np.int64),
            np.zeros(count, np.int64),
            np.zeros(count, np.int64),
            np.zeros((count, self.setup.macros.n_macros), np.int64),
        )
        ticks = run_episodes(
            first,
            _contiguous(epsilons, np.float64),
            _contiguous(guided, np.bool_),
            self.guide,
            rows,
            rng,
            self.task,
            Learning(*self.learner_settings, learner.q, learner.visits, self.visit_stamp),
            out,
        )
        sl = slice(first, first + count)
        curves.ret[sl] = out.ret
        curves.section_time_s[sl] = out.section_time
        curves.finished[sl] = out.status == ENDED_FINISHED
        curves.off_track[sl] = out.status == ENDED_OFF_TRACK
        curves.truncated[sl] = out.status == ENDED_TRUNCATED
        curves.decisions[sl] = out.decisions
        curves.ticks[sl] = out.ticks
        curves.epsilon[sl] = epsilons
        curves.macro_usage[sl] = out.usage
        return int(ticks)
