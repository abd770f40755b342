"""The two ways to run training episodes: the generic executor and the compiled loop.

:func:`make_runner` picks one (``training.path``); both fill the same :class:`Curves` from the
same generator draws, in the same order, so their results agree to the bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from macrolab.errors import ConfigError
from macrolab.execution.executor import EpisodeRecord
from macrolab.execution.results import Curves
from macrolab.execution.setup import Setup, episode_seed, make_executor
from macrolab.protocols import EpisodeStartLearner
from macrolab.simulators.base import START_POSE_OPTION, StartPose


class Runner(Protocol):
    """Runs episodes ``first .. first+count-1`` into ``curves`` and returns the ticks run."""

    name: str
    block_episodes: int

    def run(
        self,
        first: int,
        count: int,
        epsilons: np.ndarray,
        rng: np.random.Generator,
        curves: Curves,
        guided: np.ndarray,
        starts: Sequence[StartPose | None],
    ) -> int: ...


class GenericRunner:
    """Runs training episodes through the generic executor (any gymnasium simulator)."""

    name = "generic"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self.executor = make_executor(setup)
        self.block_episodes = 1

    def run(
        self,
        first: int,
        count: int,
        epsilons: np.ndarray,
        rng: np.random.Generator,
        curves: Curves,
        guided: np.ndarray,
        starts: Sequence[StartPose | None],
    ) -> int:
        """Run episodes ``first .. first+count-1`` into ``curves``; return ticks simulated.

        ``guided[i]``: episode ``first + i`` drives ``setup.guide`` (then the learner's choice,
        should the guide end before the episode does). ``starts[i]``: where it starts (None:
        the section's start; a pose: an exploring start, ``training.exploring_starts``).
        """
        learner = self.setup.learner
        start_episode = learner.start_episode if isinstance(learner, EpisodeStartLearner) else None
        ticks = 0
        for i in range(count):
            e = first + i
            epsilon = float(epsilons[i])
            if start_episode is not None:
                start_episode()

            def choose(state: int, eps: float = epsilon) -> int:
                return learner.choose(state, rng, eps)

            if guided[i]:
                assert self.setup.guide is not None
                choose = _following(self.setup.guide, choose)
            options = None if starts[i] is None else {START_POSE_OPTION: starts[i]}
            record = self.executor.run_episode(
                choose,
                seed=episode_seed(self.setup.seed, e),
                on_decision=learner.observe,
                options=options,
            )
            learner.end_episode(record.decisions)
            _store(curves, e, record, epsilon)
            ticks += record.ticks
        return ticks


def _following(sequence: Sequence[int], then: Callable[[int], int]) -> Callable[[int], int]:
    """A policy that runs ``sequence`` macro by macro, then chooses by ``then``."""
    decisions = iter([int(macro) for macro in sequence])

    def choose(state: int) -> int:
        macro = next(decisions, None)
        return then(state) if macro is None else macro

    return choose


def _store(curves: Curves, e: int, record: EpisodeRecord, epsilon: float) -> None:
    curves.ret[e] = record.ret
    curves.section_time_s[e] = record.section_time_s
    curves.finished[e] = record.finished
    curves.off_track[e] = record.off_track
    curves.truncated[e] = record.truncated
    curves.decisions[e] = len(record.decisions)
    curves.ticks[e] = record.ticks
    curves.epsilon[e] = epsilon
    curves.macro_usage[e] = record.macro_usage


def make_runner(setup: Setup) -> Runner:
    """The compiled runner when ``training.path`` allows and the parts support it."""
    path = setup.settings.path
    if path == "generic":
        return GenericRunner(setup)
    from macrolab.execution import compiled

    reason = compiled.unsupported_reason(setup)
    if reason is None:
        return compiled.CompiledRunner(setup)
    if path == "compiled":
        raise ConfigError(f"training.path=compiled is not available: {reason}")
    return GenericRunner(setup)
