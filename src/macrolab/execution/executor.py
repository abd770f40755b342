"""Macro-Action Executor, the generic path: drives any gymnasium simulator with macros only.

With no macro running, the executor asks the policy for a macro in the current discretised
state; it runs the macro's primitives in turn, holding each one's movement vector for exactly its
duration in ticks (one ``env.step`` per tick); when the macro ends, or the episode does (the
simulator terminates or truncates, or the time limit is reached, which cuts the macro), it
records one :class:`~macrolab.execution.learners.Decision` (state, macro, reward over the macro,
ticks elapsed, next state) and chooses again.

The simulator's own reward is ignored: the Reward Collector (:mod:`macrolab.execution.rewards`)
computes the per-tick reward from the observation and ``info``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.errors import DataFileError
from macrolab.execution.learners import Decision

#: Per-tick path columns recorded when ``record_path`` is set (the state after each tick).
PATH_COLUMNS: tuple[str, ...] = (
    "time_s",
    "x",
    "y",
    "progress_m",
    "lateral_m",
    "speed_mps",
    "steer",
)


@dataclass(frozen=True)
class MacroArrays:
    """Macros as flat arrays, the form both execution paths use.

    Attributes:
        movement_names: the M movement names, in the simulator's action order.
        movements: float32[P, M], every primitive of every macro, macro after macro.
        ticks: int32[P], how many ticks each primitive is held (>= 1).
        offsets: int64[K + 1], macro k's primitives are rows ``offsets[k] .. offsets[k+1]-1``.
    """

    movement_names: tuple[str, ...]
    movements: np.ndarray
    ticks: np.ndarray
    offsets: np.ndarray

    @property
    def n_macros(self) -> int:
        return len(self.offsets) - 1

    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(movements, ticks, offsets)``, as ``MacroLibrary.packed`` gives them."""
        return self.movements, self.ticks, self.offsets


def pack_for_simulator(
    library: Any, simulator_movements: Sequence[str], *, source: object = "macro library"
) -> MacroArrays:
    """Pack a ``MacroLibrary`` with its movement columns in the simulator's action order.

    Raises:
        DataFileError: the library's movement names are not exactly the simulator's (in any
            order), or it holds no macro.
    """
    names = tuple(library.movement_names)
    wanted = tuple(simulator_movements)
    if sorted(names) != sorted(wanted):
        raise DataFileError(
            source,
            f"macro movements {list(names)} do not match the simulator's action {list(wanted)}",
        )
    movements, ticks, offsets = library.packed()
    if len(offsets) < 2:
        raise DataFileError(source, "the library holds no macro")
    order = [names.index(name) for name in wanted]
    return MacroArrays(
        wanted,
        np.ascontiguousarray(np.asarray(movements, dtype=np.float32)[:, order]),
        np.ascontiguousarray(ticks, dtype=np.int32),
        np.ascontiguousarray(offsets, dtype=np.int64),
    )


@dataclass
class EpisodeRecord:
    """What one episode did.

    Attributes:
        decisions: every decision in order.
        ret: the undiscounted sum of the per-tick rewards.
        ticks: ticks simulated.
        finished: the car crossed the end of the section.
        off_track: the episode ended by leaving the track.
        truncated: cut by a time limit (the simulator's or the executor's).
        section_time_s: the section time when finished, else NaN.
        macro_usage: int64[K], how many times each macro was chosen.
        path: per-tick columns (:data:`PATH_COLUMNS`) when recorded, else None.
    """

    decisions: list[Decision]
    ret: float
    ticks: int
    finished: bool
    off_track: bool
    truncated: bool
    section_time_s: float
    macro_usage: np.ndarray
    path: dict[str, np.ndarray] | None = field(default=None, repr=False)


@dataclass(frozen=True)
class MacroStep:
    """What running one macro did (:meth:`MacroExecutor.run_macro`).

    Attributes:
        observation: the observation after the macro's last tick.
        info: the simulator's ``info`` after that tick.
        reward: the macro's reward, ``sum gamma^i r_i`` over its ticks (the executor's gamma).
        ret: ``ret_before`` plus the undiscounted sum of its per-tick rewards, added tick by
            tick (so an episode's running return is the same float as one running sum).
        ticks: ticks run (fewer than the macro's length when the episode ended inside it).
        terminated: the simulator terminated (finished or left the track).
        truncated: cut by a time limit (the simulator's or ``max_episode_ticks``).
    """

    observation: Any
    info: dict[str, Any]
    reward: float
    ret: float
    ticks: int
    terminated: bool
    truncated: bool

    @property
    def ended(self) -> bool:
        """The episode ended during this macro."""
        return self.terminated or self.truncated


class MacroExecutor:
    """Runs episodes of macros on a gymnasium simulator (see module doc).

    Args:
        env: the simulator.
        macros: the macros, packed in the simulator's movement order.
        discretiser: observation -> state index.
        reward: the Reward Collector (``reset`` / ``__call__``).
        gamma: per-tick discount for the reward inside a macro (``R = sum gamma^i r_i``).
        max_episode_ticks: cut the episode (and the running macro) after this many ticks.
    """

    def __init__(
        self,
        env: gym.Env,
        macros: MacroArrays,
        discretiser: Callable[[np.ndarray], int],
        reward: Any,
        *,
        gamma: float = 1.0,
        max_episode_ticks: int | None = None,
    ) -> None:
        self.env = env
        self.macros = macros
        self.discretiser = discretiser
        self.reward = reward
        self.gamma = float(gamma)
        self.max_episode_ticks = max_episode_ticks
        names = list(macros.movement_names)
        self._steer_column = names.index("steer") if "steer" in names else None
        from macrolab.simulators.base import tick_ms_of  # the env's package: imported

        self.tick_s = float(tick_ms_of(env)) / 1000.0
        self._actions = [np.asarray(row) for row in macros.movements]

    def run_episode(
        self,
        choose: Callable[[int], int],
        *,
        seed: int | None = None,
        on_decision: Callable[[Decision], None] | None = None,
        record_path: bool = False,
        options: dict[str, Any] | None = None,
    ) -> EpisodeRecord:
        """Run one episode; ``choose(state) -> macro`` is the policy, ``on_decision`` sees each;
        ``options`` go to the simulator's ``reset`` (an exploring start's ``start_pose``)."""
        observation, info = self.env.reset(seed=seed, options=options)
        self.reward.reset(observation, info)
        state = int(self.discretiser(observation))
        usage = np.zeros(self.macros.n_macros, dtype=np.int64)
        decisions: list[Decision] = []
        path: dict[str, list[float]] | None = (
            {column: [] for column in PATH_COLUMNS} if record_path else None
        )
        ret, t = 0.0, 0
        while True:
            macro = int(choose(state))
            usage[macro] += 1
            step = self.run_macro(macro, t, ret, path=path)
            t += step.ticks
            ret = step.ret
            observation, info = step.observation, step.info
            next_state = int(self.discretiser(observation))
            decision = Decision(
                state, macro, step.reward, step.ticks, next_state, step.terminated, step.truncated
            )
            decisions.append(decision)
            if on_decision is not None:
                on_decision(decision)
            if step.ended:
                break
            state = next_state
        finished = bool(info.get("finished", False))
        section_time = float(info.get("section_time_s", t * self.tick_s)) if finished else np.nan
        return EpisodeRecord(
            decisions=decisions,
            ret=ret,
            ticks=t,
            finished=finished,
            off_track=bool(step.terminated and not finished and info.get("off_track", False)),
            truncated=bool(step.truncated and not step.terminated),
            section_time_s=section_time,
            macro_usage=usage,
            path=None if path is None else {k: np.asarray(v) for k, v in path.items()},
        )

    def run_macro(
        self,
        macro: int,
        ticks_before: int = 0,
        ret_before: float = 0.0,
        *,
        path: dict[str, list[float]] | None = None,
    ) -> MacroStep:
        """Run one macro from the simulator's current state: each primitive held for its ticks.

        ``ticks_before`` is how many ticks the episode has run (for ``max_episode_ticks``,
        which cuts the macro and truncates), ``ret_before`` its return so far; the reward collector must have been reset with
        the episode. This is the one place a macro is executed on a gymnasium simulator: the
        executor's episodes and :class:`macrolab.wrappers.MacroActions` both step through it.
        """
        env, reward = self.env, self.reward
        movements_ticks, offsets = self.macros.ticks, self.macros.offsets
        limit = self.max_episode_ticks
        t = ticks_before
        macro_reward, ret, discount, tau = 0.0, float(ret_before), 1.0, 0
        terminated = truncated = False
        observation: Any = None
        info: dict[str, Any] = {}
        for p in range(offsets[macro], offsets[macro + 1]):
            action = self._actions[p]
            for _ in range(int(movements_ticks[p])):
                observation, _, terminated, truncated, info = env.step(action)
                t += 1
                if limit is not None and t >= limit and not terminated:
                    truncated = True
                r = float(reward(observation, action, info, terminated, truncated))
                macro_reward += discount * r
                discount *= self.gamma
                ret += r
                tau += 1
                if path is not None:
                    self._record(path, t, info, action)
                if terminated or truncated:
                    return MacroStep(
                        observation, info, macro_reward, ret, tau, bool(terminated),
                        bool(truncated),
                    )  # fmt: skip
        return MacroStep(observation, info, macro_reward, ret, tau, False, False)

    def _record(
        self, path: dict[str, list[float]], t: int, info: dict[str, Any], action: np.ndarray
    ) -> None:
        path["time_s"].append(t * self.tick_s)
        for column in ("x", "y", "progress_m", "lateral_m", "speed_mps"):
            path[column].append(float(info.get(column, np.nan)))
        steer = float(action[self._steer_column]) if self._steer_column is not None else np.nan
        path["steer"].append(steer)
