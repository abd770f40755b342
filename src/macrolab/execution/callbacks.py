"""Training callbacks: what happens around the learning loop, each one object chosen by config.

As Stable-Baselines3's ``BaseCallback``: the loop (:func:`macrolab.execution.training.train`)
calls every callback at the same few points, and each does one thing there. The loop runs
episodes in blocks (``training.block_episodes`` on the compiled path, 1 on the generic one) and
stops between blocks where a callback asks (:meth:`TrainingCallback.stop_at`), so the compiled
loop runs as fast with callbacks as without: no Python call inside a block.

The built-ins, registered as components of kind ``callback`` and listed in
``conf/callbacks/default.yaml`` (the defaults' one source):

* ``progress`` (:class:`ProgressBar`): the tqdm bar (``training.progress``);
* ``evaluation`` (:class:`PeriodicEvaluation`): a greedy evaluation every ``training.eval_every``;
* ``checkpoint`` (:class:`Checkpointing`): a checkpoint every ``training.checkpoint_every``, at
  the end and on Ctrl-C; kept after a finished run only with ``training.keep_checkpoint``;
* ``interrupt`` (:class:`CtrlC`): Ctrl-C becomes a flag checked between blocks, so the state
  stays consistent; the run then stops with :class:`TrainingInterrupted` after the checkpoint.

They run in the order of their ``order`` (progress, evaluation, checkpoint, then yours, MLflow,
then the interrupt), so a checkpoint holds the evaluation of its episode and Ctrl-C stops after
the checkpoint. The experiment adds MLflow logging
(:class:`macrolab.experiment.mlflow_callback.MLflowCallback`) when tracking is on.

A plugin adds its own with ``@registry.register("callback", "<name>")`` on a
:class:`TrainingCallback` subclass and ``+callbacks.<key>={name: <name>, ...}``.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from tqdm.auto import tqdm

from macrolab import registry
from macrolab.cputime import cpu_seconds
from macrolab.errors import ConfigError
from macrolab.execution.checkpoint import save_checkpoint
from macrolab.execution.results import Curves, EpisodeMetrics, Evaluation
from macrolab.execution.settings import CHECKPOINT_NAME, TrainingInterrupted
from macrolab.execution.setup import Setup, discretiser_spec

#: The built-in callbacks' config (the defaults' one source; ``train`` reads it when given none).
DEFAULT_CALLBACKS = "pkg://macrolab.conf/callbacks/default.yaml"


@dataclass
class TrainingState:
    """The run as the callbacks see it (the loop keeps it current).

    Attributes:
        setup: the built parts and settings.
        rng: the training generator (a checkpoint saves its exact state).
        curves: the per-episode curves, filled up to ``episode``.
        evaluations: the greedy evaluations so far (restored ones first).
        episode: episodes done.
        runner: ``compiled`` or ``generic``.
        out_dir: where results and checkpoints go (None: nothing is written).
        emit_evaluation: hands a new evaluation to every callback's ``on_evaluation``.
        stop_requested: Ctrl-C arrived; the loop stops after this block's callbacks.
        checkpoint_path: where checkpoints are saved (None: no checkpoints).
        resumed_wall_s, resumed_cpu_s: training wall and CPU seconds of the runs this one
            resumed from (a checkpoint's ``wall_s``, ``cpu_s``); ``wall_s``: this run's so far;
            ``cpu_began``: :func:`~macrolab.cputime.cpu_seconds` when this run started.
        files: name -> path of what was written to ``out_dir``.
        exploring: bool[episodes], the episodes that start part-way along the section
            (``training.exploring_starts``; empty: none): their times are not the section's.
    """

    setup: Setup
    rng: np.random.Generator
    curves: Curves
    evaluations: list[Evaluation]
    episode: int
    runner: str
    out_dir: Path | None
    emit_evaluation: Callable[[Evaluation], None]
    stop_requested: bool = False
    checkpoint_path: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)
    resumed_wall_s: float = 0.0
    resumed_cpu_s: float = 0.0
    wall_s: float = 0.0
    cpu_began: float = field(default_factory=cpu_seconds)
    exploring: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))

    def section_times(self) -> np.ndarray:
        """Each episode's section time: NaN unless it finished, and for an exploring start."""
        curves = self.curves
        times = np.where(curves.finished, curves.section_time_s, np.nan)
        if len(self.exploring) == len(times):
            times[self.exploring] = np.nan
        return times

    def evaluate(self, episodes_done: int) -> Evaluation:
        """A greedy evaluation on the path training runs on (compiled: in numba, same result)."""
        from macrolab.execution.evaluation import evaluate

        return evaluate(self.setup, episodes_done, path=self.runner)


class TrainingCallback:
    """The base class: override the hooks you need (each default does nothing).

    ``order``: callbacks run in ascending order at each hook (ties keep the given order).
    """

    order: ClassVar[int] = 50

    def on_training_start(self, state: TrainingState) -> None:
        """Before the first episode (after a resume has restored the state)."""

    def stop_at(self, episode: int) -> int | None:
        """The next episode count > ``episode`` at which a block must end for this callback."""
        return None

    def on_episode_end(self, metrics: EpisodeMetrics) -> None:
        """After each episode, in episode order (called after its block)."""

    def on_block_end(self, state: TrainingState) -> None:
        """Between blocks, with ``state.episode`` episodes done and the state consistent."""

    def on_evaluation(self, evaluation: Evaluation) -> None:
        """After each greedy evaluation (periodic and final)."""

    def on_training_end(self, state: TrainingState) -> None:
        """After the final evaluation, with the results written (``state.files``)."""

    def close(self) -> None:
        """Always called last, also when training stops on an error or Ctrl-C."""


class CallbackList(TrainingCallback):
    """Several callbacks as one, in ``order``."""

    def __init__(self, callbacks: Iterable[TrainingCallback]) -> None:
        self.callbacks = sorted(callbacks, key=lambda callback: callback.order)
        base = TrainingCallback.on_episode_end
        #: whether any callback reads per-episode metrics (else none are made)
        self.wants_episodes = any(
            type(callback).on_episode_end is not base for callback in self.callbacks
        )

    def on_training_start(self, state: TrainingState) -> None:
        for callback in self.callbacks:
            callback.on_training_start(state)

    def stop_at(self, episode: int) -> int | None:
        stops = [callback.stop_at(episode) for callback in self.callbacks]
        found = [stop for stop in stops if stop is not None]
        return min(found) if found else None

    def on_episode_end(self, metrics: EpisodeMetrics) -> None:
        for callback in self.callbacks:
            callback.on_episode_end(metrics)

    def on_block_end(self, state: TrainingState) -> None:
        for callback in self.callbacks:
            callback.on_block_end(state)

    def on_evaluation(self, evaluation: Evaluation) -> None:
        for callback in self.callbacks:
            callback.on_evaluation(evaluation)

    def on_training_end(self, state: TrainingState) -> None:
        for callback in self.callbacks:
            callback.on_training_end(state)

    def close(self) -> None:
        for callback in reversed(self.callbacks):
            callback.close()


class EpisodeFunction(TrainingCallback):
    """A plain function of :class:`EpisodeMetrics` as a callback (as SB3's ``ConvertCallback``)."""

    def __init__(self, function: Callable[[EpisodeMetrics], None]) -> None:
        self.function = function

    def on_episode_end(self, metrics: EpisodeMetrics) -> None:
        self.function(metrics)


def _next_multiple(e: int, every: int) -> int:
    return (e // every + 1) * every


@registry.register("callback", "progress")
class ProgressBar(TrainingCallback):
    """The tqdm progress bar of training (``training.progress``; none off a terminal)."""

    order = 0

    def __init__(self) -> None:
        self.bar: Any = None

    def on_training_start(self, state: TrainingState) -> None:
        settings = state.setup.settings
        self.bar = tqdm(
            total=settings.episodes,
            initial=state.episode,
            disable=None if settings.progress else True,  # None: none off a terminal
            desc=f"train ({state.runner})",
            unit="ep",
            dynamic_ncols=True,
        )

    def on_block_end(self, state: TrainingState) -> None:
        self.bar.update(state.episode - self.bar.n)

    def on_evaluation(self, evaluation: Evaluation) -> None:
        if self.bar is None:
            return
        if evaluation.completed:
            text = f"eval {evaluation.section_time_s:.3f} s"
        else:
            text = "eval off-track" if evaluation.off_track else "eval unfinished"
        self.bar.set_postfix_str(text)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@registry.register("callback", "evaluation")
class PeriodicEvaluation(TrainingCallback):
    """A greedy evaluation every ``training.eval_every`` episodes (the final one is the loop's)."""

    order = 10

    def __init__(self) -> None:
        self.every = 0
        self.episodes = 0

    def on_training_start(self, state: TrainingState) -> None:
        self.every = state.setup.settings.eval_every
        self.episodes = state.setup.settings.episodes
        start = state.episode
        done = {evaluation.episode for evaluation in state.evaluations}
        if 0 < start < self.episodes and start % self.every == 0 and start not in done:
            # a finished run's checkpoint is saved before its final evaluation: continued with
            # more episodes, the run owes the periodic one an uninterrupted run makes here
            state.evaluations.append(state.evaluate(start))

    def stop_at(self, episode: int) -> int | None:
        return _next_multiple(episode, self.every)

    def on_block_end(self, state: TrainingState) -> None:
        e = state.episode
        if e % self.every == 0 and e < self.episodes:
            evaluation = state.evaluate(e)
            state.evaluations.append(evaluation)
            state.emit_evaluation(evaluation)


@registry.register("callback", "checkpoint")
class Checkpointing(TrainingCallback):
    """A checkpoint every ``training.checkpoint_every`` episodes, at the end and on Ctrl-C."""

    order = 20

    def __init__(self) -> None:
        self.every = 0

    def on_training_start(self, state: TrainingState) -> None:
        self.every = state.setup.settings.checkpoint_every
        if state.out_dir is not None:
            state.checkpoint_path = state.out_dir / CHECKPOINT_NAME

    def stop_at(self, episode: int) -> int | None:
        return _next_multiple(episode, self.every)

    def on_block_end(self, state: TrainingState) -> None:
        e = state.episode
        due = e % self.every == 0 or e == state.setup.settings.episodes
        if state.checkpoint_path is not None and (due or state.stop_requested):
            save_state(state)

    def on_training_end(self, state: TrainingState) -> None:
        path = state.checkpoint_path
        if path is None:
            return
        if state.setup.settings.keep_checkpoint:
            state.files["checkpoint"] = path
        else:  # finished: the results hold all it had to resume
            path.unlink(missing_ok=True)


def save_state(state: TrainingState) -> None:
    """Write the checkpoint of ``state`` (learner, curves so far, rng, evaluations)."""
    assert state.checkpoint_path is not None
    setup, episode = state.setup, state.episode
    save_checkpoint(
        state.checkpoint_path,
        episode=episode,
        fingerprint=setup.fingerprint,
        rng_state=state.rng.bit_generator.state,
        arrays={**setup.learner.state_dict(), **state.curves.truncated_to(episode).arrays()},
        header={
            "discretiser": discretiser_spec(setup.discretiser),
            "evaluations": [ev.summary() for ev in state.evaluations],
            "wall_s": state.resumed_wall_s + state.wall_s,
            "cpu_s": state.resumed_cpu_s + cpu_seconds() - state.cpu_began,
        },
    )


@registry.register("callback", "interrupt")
class CtrlC(TrainingCallback):
    """Ctrl-C as a flag checked between blocks; then stop after the checkpoint (a second
    Ctrl-C stops at once). Only in the main thread (signals reach no other)."""

    order = 90

    def __init__(self) -> None:
        self.previous: Any = None
        self.installed = False

    def on_training_start(self, state: TrainingState) -> None:
        if threading.current_thread() is not threading.main_thread():
            return

        def handler(signum: int, frame: Any) -> None:
            if state.stop_requested:  # a second Ctrl-C: stop now
                raise KeyboardInterrupt
            state.stop_requested = True

        self.previous = signal.signal(signal.SIGINT, handler)
        self.installed = True

    def on_block_end(self, state: TrainingState) -> None:
        if state.stop_requested and state.episode < state.setup.settings.episodes:
            if state.checkpoint_path is None:
                raise KeyboardInterrupt
            raise TrainingInterrupted(state.checkpoint_path, state.episode)

    def close(self) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self.previous)
            self.installed = False


def load_callbacks_config(node: Mapping[str, Any] | None) -> dict[str, Any]:
    """The ``callbacks`` node: given, or :data:`DEFAULT_CALLBACKS` (for ``train`` from Python)."""
    if node is not None:
        return dict(node)
    import yaml

    from macrolab.files import resolve_package_path

    text = resolve_package_path(DEFAULT_CALLBACKS).read_text(encoding="utf-8")
    return dict(yaml.safe_load(text) or {})


def build_callbacks(node: Mapping[str, Any] | None) -> list[TrainingCallback]:
    """The callbacks of a ``callbacks`` node (``key: {name: ..., params}``; null: left out)."""
    built = []
    for key, entry in load_callbacks_config(node).items():
        if entry is None:
            continue
        if not isinstance(entry, Mapping):
            raise ConfigError(
                f"callbacks.{key} must be a mapping with a 'name' (or null), got {entry!r}"
            )
        callback = registry.build("callback", entry)
        if not isinstance(callback, TrainingCallback):
            raise ConfigError(
                f"callbacks.{key}: {entry.get('name')!r} builds a {type(callback).__name__}, "
                "not a TrainingCallback"
            )
        built.append(callback)
    return built


def as_callbacks(
    given: Sequence[TrainingCallback | Callable[[EpisodeMetrics], None]],
) -> list[TrainingCallback]:
    """Callback objects as they are, plain per-episode functions wrapped."""
    return [c if isinstance(c, TrainingCallback) else EpisodeFunction(c) for c in given]
