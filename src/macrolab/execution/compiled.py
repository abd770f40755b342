"""Compiled fast path (numba): executor + learner + built-in simulator, no Python per tick.

:func:`run_episodes` is the generic executor (:mod:`macrolab.execution.executor`), the grid
discretiser (one grid or several offset tilings), the ``SectionTimeReward`` formula and both
learners (Monte Carlo every/first visit, constant step; SMDP Q-learning; epsilon-greedy, UCB1 or
one explored state per episode) written as one numba loop over the built-in simulator's compiled step
(:mod:`macrolab.simulators.track_driving.compiled`). Python runs once per block of episodes
(progress bar, callbacks, checkpoints, Ctrl-C), never per tick or per decision.

One meaning on both paths: the same ticks per primitive, the same cut at episode end, the same
per-tick reward in the same floating-point order, the same learner updates, and the same random
draws: the training ``numpy.random.Generator`` is passed into numba, which draws from the same
bit generator with the same ``random()`` doubles and advances its state in place. With a
noise-free simulator the two paths therefore produce identical Q-tables, curves and evaluations
for the same seed (``tests/execution/test_paths_agree.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from macrolab.compiling import announce
from macrolab.execution.discretisers import GridDiscretiser
from macrolab.execution.learners import MONTE_CARLO, Q_LEARNING, TabularLearner
from macrolab.execution.rewards import SectionTimeReward
from macrolab.simulators.track_driving import compiled as sim

announce()  # one line on stderr if this process compiles a kernel

#: Episode outcome codes in ``out_status``.
ENDED_RUNNING = 0  # not used for finished episodes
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
        # reset(lateral_m, speed_mps, heading_offset_rad), as the Env's noise-free reset
        "start": np.array(
            [base.start_lateral_m, max(base.start_speed_mps, 0.0), 0.0], dtype=np.float64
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


@njit(cache=True)
def _state_index(
    obs: np.ndarray,
    feature_index: np.ndarray,
    edges: np.ndarray,
    edge_offsets: np.ndarray,
    strides: np.ndarray,
    obs_low: np.ndarray,
    obs_high: np.ndarray,
) -> int:
    """The grid cell of a float64 observation, rounded and clipped as the Env reports it."""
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
def _state_code(
    obs: np.ndarray,
    feature_index: np.ndarray,
    edges: np.ndarray,
    edge_offsets: np.ndarray,
    strides: np.ndarray,
    obs_low: np.ndarray,
    obs_high: np.ndarray,
    n_tile_states: int,
) -> int:
    """The state code of :meth:`GridDiscretiser.__call__`: ``sum_t cell_t n^t`` over the tilings."""
    code = 0
    for t in range(edges.shape[0] - 1, -1, -1):
        cell = _state_index(obs, feature_index, edges[t], edge_offsets, strides, obs_low, obs_high)
        code = code * n_tile_states + cell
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
def run_episodes(
    first_episode: int,
    epsilons: np.ndarray,
    rng: Any,
    # guided episodes: guided[i] drives the guide sequence (then chooses as usual)
    guided: np.ndarray,
    guide: np.ndarray,
    # macros
    movements: np.ndarray,
    primitive_ticks: np.ndarray,
    offsets: np.ndarray,
    # discretiser (edges: one row per tiling)
    feature_index: np.ndarray,
    edges: np.ndarray,
    edge_offsets: np.ndarray,
    strides: np.ndarray,
    obs_low: np.ndarray,
    obs_high: np.ndarray,
    n_tile_states: int,
    # reward: time cost per tick, progress per m, off-track penalty, finish bonus
    reward_parameters: np.ndarray,
    # learner
    learner_kind: int,
    gamma: float,
    alpha: float,
    first_visit: bool,
    ucb_c: float,
    one_state_per_episode: bool,
    q: np.ndarray,
    visits: np.ndarray,
    visit_stamp: np.ndarray,
    # simulator
    segments: np.ndarray,
    track_info: np.ndarray,
    car: np.ndarray,
    course: np.ndarray,
    start: np.ndarray,
    n_features: int,
    max_ticks: int,
    # per-episode outputs
    out_return: np.ndarray,
    out_section_time: np.ndarray,
    out_status: np.ndarray,
    out_decisions: np.ndarray,
    out_ticks: np.ndarray,
    out_usage: np.ndarray,
) -> int:
    """Train ``len(epsilons)`` episodes in place (Q, visits, rng, outputs); return ticks run."""
    state_arr = np.zeros(sim.N_STATE)
    obs = np.zeros(n_features)
    capacity = max_ticks + 1
    d_state = np.zeros(capacity, np.int64)
    d_macro = np.zeros(capacity, np.int64)
    d_reward = np.zeros(capacity)
    d_ticks = np.zeros(capacity, np.int64)
    first_flag = np.zeros(capacity, np.bool_)
    n_macros = q.shape[1]
    episode_choice = np.full(q.shape[0], -1, np.int64)
    tilings = edges.shape[0]
    tiled = np.zeros((1, n_macros))  # Q(state, .) over several tilings
    no_visits = np.zeros((1, n_macros), np.int64)  # UCB needs a single grid
    time_cost = reward_parameters[0]
    progress_weight = reward_parameters[1]
    penalty = reward_parameters[2]
    bonus = reward_parameters[3]
    unfinished = reward_parameters[4]
    section_length = course[sim.C_SECTION_LENGTH]
    total_ticks = 0
    for i in range(len(epsilons)):
        epsilon = epsilons[i]
        forced = guided[i]
        sim.reset(state_arr, segments, track_info, course, start[0], start[1], start[2])
        sim.observe(state_arr, segments, track_info, course, obs)
        state = _state_code(
            obs, feature_index, edges, edge_offsets, strides, obs_low, obs_high, n_tile_states
        )
        last_distance = state_arr[sim.S_PROGRESS]
        was_off = state_arr[sim.S_IS_OFF_TRACK] > 0.5
        ret = 0.0
        t = 0
        n_dec = 0
        status = sim.RUNNING
        truncated = False
        deviated = False
        while True:
            key = state % n_tile_states  # one_state_per_episode: the first grid's cell
            if forced and n_dec < len(guide):
                macro = guide[n_dec]
            elif one_state_per_episode and episode_choice[key] >= 0:
                macro = episode_choice[key]
            elif (
                one_state_per_episode and not deviated and epsilon > 0.0 and rng.random() < epsilon
            ):
                macro = min(int(rng.random() * n_macros), n_macros - 1)
                deviated = True
                episode_choice[key] = macro
            else:  # mirror of TabularLearner.choose
                explore = 0.0 if one_state_per_episode else epsilon
                if tilings == 1:
                    macro = _choose(q, visits, state, explore, ucb_c, rng)
                else:
                    _tiled_values(q, state, tilings, n_tile_states, tiled)
                    macro = _choose(tiled, no_visits, 0, explore, 0.0, rng)
                if one_state_per_episode:
                    episode_choice[key] = macro
            out_usage[i, macro] += 1
            macro_reward = 0.0
            discount = 1.0
            tau = 0
            ended = False
            for p in range(offsets[macro], offsets[macro + 1]):
                steer = movements[p, 0]
                accel = movements[p, 1]
                brake = movements[p, 2]
                for _ in range(primitive_ticks[p]):
                    status = sim.step_tick(
                        state_arr, steer, accel, brake, segments, track_info, car, course
                    )
                    t += 1
                    terminated = status == sim.FINISHED or status == sim.OFF_TRACK
                    if status == sim.TIMEOUT or (t >= max_ticks and not terminated):
                        truncated = True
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
                    macro_reward += discount * r
                    discount *= gamma
                    ret += r
                    tau += 1
                    if terminated or truncated:
                        ended = True
                        break
                if ended:
                    break
            sim.observe(state_arr, segments, track_info, course, obs)
            next_state = _state_code(
                obs, feature_index, edges, edge_offsets, strides, obs_low, obs_high, n_tile_states
            )
            terminal = status == sim.FINISHED or status == sim.OFF_TRACK
            d_state[n_dec] = state
            d_macro[n_dec] = macro
            d_reward[n_dec] = macro_reward
            d_ticks[n_dec] = tau
            n_dec += 1
            if learner_kind == 1:  # SMDP Q-learning, online
                target = macro_reward
                if not terminal:
                    if tilings == 1:
                        best_next = _row_max(q, next_state)
                    else:
                        _tiled_values(q, next_state, tilings, n_tile_states, tiled)
                        best_next = _row_max(tiled, 0)
                    target += math.pow(gamma, float(tau)) * best_next
                for tile in range(tilings):
                    row = _tile_row(state, tile, n_tile_states)
                    visits[row, macro] += 1
                    q[row, macro] += alpha * (target - q[row, macro])
            if ended:
                break
            state = next_state
        if learner_kind == 0:  # Monte Carlo, backwards over the episode
            stamp = first_episode + i
            if first_visit:
                for j in range(n_dec):
                    s = d_state[j]
                    b = d_macro[j]
                    first_flag[j] = visit_stamp[s, b] != stamp
                    visit_stamp[s, b] = stamp
            g = 0.0
            for j in range(n_dec - 1, -1, -1):
                g = d_reward[j] + math.pow(gamma, float(d_ticks[j])) * g
                if first_visit and not first_flag[j]:
                    continue
                b = d_macro[j]
                for tile in range(tilings):
                    s = _tile_row(d_state[j], tile, n_tile_states)
                    visits[s, b] += 1
                    if alpha * visits[s, b] > 1.0:  # constant step once 1/N is below it
                        q[s, b] += alpha * (g - q[s, b])
                    else:  # Eq. 8: the plain average of every return so far
                        q[s, b] += (g - q[s, b]) / visits[s, b]
        if one_state_per_episode:
            for j in range(n_dec):
                episode_choice[d_state[j] % n_tile_states] = -1
        out_return[i] = ret
        out_decisions[i] = n_dec
        out_ticks[i] = t
        if status == sim.FINISHED:
            out_status[i] = ENDED_FINISHED
            out_section_time[i] = state_arr[sim.S_FINISH_TIME]
        elif status == sim.OFF_TRACK:
            out_status[i] = ENDED_OFF_TRACK
            out_section_time[i] = np.nan
        else:
            out_status[i] = ENDED_TRUNCATED
            out_section_time[i] = np.nan
        total_ticks += t
    return total_ticks


class CompiledRunner:
    """Runs training episodes in blocks through :func:`run_episodes`."""

    name = "compiled"

    def __init__(self, setup: Any) -> None:
        self.setup = setup
        model = simulator_model(setup.env)
        self.model = model
        self.block_episodes = setup.settings.block_episodes
        self.movements = np.ascontiguousarray(setup.macros.movements, dtype=np.float64)
        self.ticks = np.ascontiguousarray(setup.macros.ticks, dtype=np.int64)
        self.offsets = np.ascontiguousarray(setup.macros.offsets, dtype=np.int64)
        index, edges, edge_offsets, strides = setup.discretiser.grid_arrays()
        self.grid = (
            np.ascontiguousarray(index, dtype=np.int64),
            np.ascontiguousarray(edges, dtype=np.float64),
            np.ascontiguousarray(edge_offsets, dtype=np.int64),
            np.ascontiguousarray(strides, dtype=np.int64),
        )
        self.n_tile_states = int(
            getattr(setup.discretiser, "n_tile_states", setup.discretiser.n_states)
        )
        self.reward_parameters = setup.reward.compiled_parameters()
        kind, gamma, alpha, first_visit = setup.learner.compiled_parameters()
        self.learner_parameters = (int(kind), float(gamma), float(alpha), bool(first_visit))
        self.visit_stamp = np.full(setup.learner.q.shape, -1, dtype=np.int64)
        guide = setup.guide if setup.guide is not None else np.zeros(0, dtype=np.int64)
        self.guide = np.ascontiguousarray(guide, dtype=np.int64)

    def run(
        self,
        first: int,
        count: int,
        epsilons: np.ndarray,
        rng: np.random.Generator,
        curves: Any,
        guided: np.ndarray,
    ) -> int:
        setup, model = self.setup, self.model
        learner = setup.learner
        n_macros = setup.macros.n_macros
        out_return = np.zeros(count)
        out_time = np.full(count, np.nan)
        out_status = np.zeros(count, np.int64)
        out_decisions = np.zeros(count, np.int64)
        out_ticks = np.zeros(count, np.int64)
        out_usage = np.zeros((count, n_macros), np.int64)
        kind, gamma, alpha, first_visit = self.learner_parameters
        ticks = run_episodes(
            first,
            np.ascontiguousarray(epsilons, dtype=np.float64),
            rng,
            np.ascontiguousarray(guided, dtype=np.bool_),
            self.guide,
            self.movements,
            self.ticks,
            self.offsets,
            *self.grid,
            model["observation_low"],
            model["observation_high"],
            self.n_tile_states,
            self.reward_parameters,
            kind,
            gamma,
            alpha,
            first_visit,
            float(getattr(learner, "ucb_c", 0.0)),
            getattr(learner, "exploration", "epsilon_greedy") == "one_state_per_episode",
            learner.q,
            learner.visits,
            self.visit_stamp,
            model["segments"],
            model["track_info"],
            model["car"],
            model["course"],
            model["start"],
            int(model["n_features"]),
            int(setup.max_episode_ticks),
            out_return,
            out_time,
            out_status,
            out_decisions,
            out_ticks,
            out_usage,
        )
        sl = slice(first, first + count)
        curves.ret[sl] = out_return
        curves.section_time_s[sl] = out_time
        curves.finished[sl] = out_status == ENDED_FINISHED
        curves.off_track[sl] = out_status == ENDED_OFF_TRACK
        curves.truncated[sl] = out_status == ENDED_TRUNCATED
        curves.decisions[sl] = out_decisions
        curves.ticks[sl] = out_ticks
        curves.epsilon[sl] = epsilons
        curves.macro_usage[sl] = out_usage
        return int(ticks)
