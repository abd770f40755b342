"""Training: episodes of macros, with callbacks around them; the execution stage's entry point.

:func:`train` is what ``macrolab-train`` and the main job call. It builds and checks every part
first (:func:`~macrolab.execution.setup.prepare`), so a mistake costs nothing; then runs
``training.episodes`` episodes on the compiled path (numba, built-in simulator) when it can and
on the generic gymnasium path otherwise (:mod:`~macrolab.execution.runners`), in blocks, with
the callbacks (:mod:`~macrolab.execution.callbacks`: progress bar, periodic evaluation,
checkpoints, Ctrl-C, and the caller's own) called between blocks; then the final greedy
evaluation (:mod:`~macrolab.execution.evaluation`), and the results written.

Reproducibility: one ``numpy.random.Generator`` seeded by ``seed`` drives every exploration and
tie-breaking draw of training, on both paths, in the same order; each episode resets the
simulator with a seed derived from ``(seed, episode)``, and whether it is guided or an
exploring start (and where) is drawn from ``(seed, episode)`` too; each greedy evaluation uses
a generator derived from ``(seed, episodes done)``. A checkpoint holds the generator's exact state, so
resuming gives the result of the uninterrupted run.

The names other modules import from here (settings, results, setup) are re-exported.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.errors import ConfigError
from macrolab.execution.callbacks import (
    CallbackList,
    TrainingCallback,
    TrainingState,
    as_callbacks,
    build_callbacks,
)
from macrolab.execution.checkpoint import check_against, restore_rng
from macrolab.execution.evaluation import evaluate
from macrolab.execution.learners import Decision
from macrolab.execution.results import Curves, EpisodeMetrics, Evaluation, TrainingResult
from macrolab.execution.runners import Runner, make_runner
from macrolab.execution.settings import (
    CHECKPOINT_NAME,
    PATHS,
    RESULT_NEUTRAL_KEYS,
    TRAINING_KEYS,
    TrainingInterrupted,
    TrainingSettings,
)
from macrolab.execution.setup import (
    Setup,
    build_simulator,
    discretiser_spec,
    episode_seed,
    evaluation_rng,
    exploring_starts,
    guided_episodes,
    load_library,
    prepare,
)
from macrolab.files import atomic_write_bytes, atomic_write_text, columns_csv
from macrolab.simulators.base import StartPose

EpisodeCallback = Callable[[EpisodeMetrics], None]


def train(
    *,
    simulator: gym.Env | Mapping[str, Any],
    discretiser: Mapping[str, Any],
    reward: Mapping[str, Any],
    learner: Mapping[str, Any],
    training: Mapping[str, Any] | None,
    library: Any,
    seed: int,
    out_dir: str | Path | None = None,
    callbacks: Sequence[TrainingCallback | EpisodeCallback] = (),
    callbacks_config: Mapping[str, Any] | None = None,
) -> TrainingResult:
    """Learn which macro to run where; see the module doc and ``docs/execution.md``.

    Args:
        simulator: the ``simulator`` config node (or a built gymnasium env).
        discretiser, reward, learner: their config nodes (``name`` plus parameters).
        training: the ``training`` node (:class:`TrainingSettings`).
        library: a ``MacroLibrary`` or the path of a library file.
        seed: seeds every random draw of the run.
        out_dir: where checkpoints and results are written (nothing is written when None).
        callbacks: more callbacks (:class:`TrainingCallback` objects, or functions called with
            each episode's :class:`EpisodeMetrics`, in episode order).
        callbacks_config: the ``callbacks`` config node (None: ``conf/callbacks/default.yaml``).

    Raises:
        MacrolabError: bad input (one line), before any episode runs.
        TrainingInterrupted: Ctrl-C; a checkpoint was saved first.
    """
    setup = prepare(
        simulator=simulator,
        discretiser=discretiser,
        reward=reward,
        learner=learner,
        training=training,
        library=library,
        seed=seed,
    )
    chosen = CallbackList([*build_callbacks(callbacks_config), *as_callbacks(callbacks)])
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    settings = setup.settings
    guided, starts = _episode_starts(setup)
    state = _start(setup, out, chosen)
    state.exploring = np.array([pose is not None for pose in starts], dtype=np.bool_)
    runner = make_runner(setup)
    state.runner = runner.name
    try:
        chosen.on_training_start(state)
        ticks = _run_blocks(state, runner, chosen, guided, starts)
        wall = state.wall_s
        final = state.evaluate(settings.episodes)
        state.evaluations.append(final)
        chosen.on_evaluation(final)
        result = TrainingResult(
            q=setup.learner.q.copy(),
            visits=setup.learner.visits.copy(),
            curves=state.curves,
            evaluations=state.evaluations,
            final=final,
            path_used=runner.name,
            discretiser=setup.discretiser,
            episodes=settings.episodes,
            wall_s=wall,
            ticks_per_s=ticks / wall if wall > 0 else float("nan"),
            resumed_wall_s=state.resumed_wall_s,
            resumed_cpu_s=state.resumed_cpu_s,
            guided=guided,
            exploring=state.exploring,
        )
        if out is not None:
            state.files.update(write_results(out, setup, result))
        chosen.on_training_end(state)
        result.files = state.files
    finally:
        chosen.close()
    return result


def _episode_starts(setup: Setup) -> tuple[np.ndarray, list[StartPose | None]]:
    """Which episodes drive the guide, and where each starts (None: on the line); drawn from
    ``(seed, episode)`` alone, so a resumed run draws the same."""
    settings = setup.settings
    guided = guided_episodes(setup.seed, 0, settings.episodes, settings.guide_share)
    starts = exploring_starts(
        setup.env, setup.seed, 0, settings.episodes, settings.exploring_starts, guided
    )
    return guided, starts


def _run_blocks(
    state: TrainingState,
    runner: Runner,
    callbacks: CallbackList,
    guided: np.ndarray,
    starts: Sequence[StartPose | None],
) -> int:
    """Train from ``state.episode`` to the end in blocks (``state.wall_s`` counts the wall
    seconds); return the ticks simulated."""
    setup = state.setup
    episodes = setup.settings.episodes
    ticks = 0
    while state.episode < episodes:
        e = state.episode
        stop = callbacks.stop_at(e)
        end = min(episodes, e + runner.block_episodes, episodes if stop is None else stop)
        epsilons = setup.learner.epsilon.values(e, end - e)
        began = time.perf_counter()
        ticks += runner.run(
            e, end - e, epsilons, state.rng, state.curves, guided[e:end], starts[e:end]
        )
        state.wall_s += time.perf_counter() - began
        if callbacks.wants_episodes:
            for episode in range(e, end):
                callbacks.on_episode_end(state.curves.metrics(episode))
        state.episode = end
        callbacks.on_block_end(state)
    return ticks


def _start(setup: Setup, out: Path | None, callbacks: CallbackList) -> TrainingState:
    """The state training starts from: fresh, or restored from ``training.resume``."""
    settings = setup.settings
    state = TrainingState(
        setup=setup,
        rng=np.random.default_rng(setup.seed),
        curves=Curves.empty(settings.episodes, setup.macros.n_macros),
        evaluations=[],
        episode=0,
        runner="",
        out_dir=out,
        emit_evaluation=callbacks.on_evaluation,
    )
    if setup.checkpoint is not None:
        _restore(state)
    return state


def _restore(state: TrainingState) -> None:
    """Learner, generator, curves and evaluations from the checkpoint, checked first."""
    setup = state.setup
    checkpoint = setup.checkpoint
    assert checkpoint is not None
    settings = setup.settings
    start = checkpoint.episode
    expected = {
        **setup.learner.state_dict(),
        **Curves.empty(start, setup.macros.n_macros).arrays(),
    }
    check_against(
        settings.resume, checkpoint, expected, episodes=settings.episodes,
        n_macros=setup.macros.n_macros,
    )  # fmt: skip
    if start > settings.episodes:
        raise ConfigError(
            f"training.episodes={settings.episodes} is fewer than the {start} episodes "
            f"already in checkpoint {settings.resume}"
        )
    restore_rng(settings.resume, state.rng, checkpoint.rng_state)
    setup.learner.load_state_dict(checkpoint.arrays)
    saved = Curves.from_arrays(checkpoint.arrays)
    state.curves = saved.truncated_to(start).grown(settings.episodes)
    state.evaluations = [
        _saved_evaluation(item) for item in checkpoint.header.get("evaluations", [])
    ]
    state.episode = start
    # 0 from a checkpoint saved before these were kept
    state.resumed_wall_s = float(checkpoint.header.get("wall_s", 0.0))
    state.resumed_cpu_s = float(checkpoint.header.get("cpu_s", 0.0))


def _saved_evaluation(item: Mapping[str, Any]) -> Evaluation:
    """An evaluation from a checkpoint's header (its summary; no path)."""
    return Evaluation(
        episode=int(item["episode"]),
        section_time_s=float("nan") if item["section_time_s"] is None else item["section_time_s"],
        completed=bool(item["completed"]),
        off_track=bool(item["off_track"]),
        ret=float(item["return"]),
        ticks=int(item["ticks"]),
        decisions=int(item["decisions"]),
        macros=list(item["macros"]),
        path={},
    )


def write_results(out: Path, setup: Setup, result: TrainingResult) -> dict[str, Path]:
    """Write the Q-table, curves and evaluations beside each other, each atomically."""
    files = {
        "q_table": out / "q_table.npz",
        "curves": out / "curves.csv",
        "curves_npz": out / "curves.npz",
        "evaluation": out / "evaluation.json",
        "eval_path": out / "eval_path.csv",
    }
    spec = discretiser_spec(setup.discretiser)
    atomic_write_bytes(
        files["q_table"],
        lambda handle: np.savez_compressed(  # most of a tile-coded table is never visited
            handle,
            q=result.q,
            visits=result.visits,
            features=np.array(list(spec), dtype=str),
            edges=np.array(json.dumps(spec)),
        ),
    )
    atomic_write_text(files["curves"], result.curves.to_csv())
    atomic_write_bytes(
        files["curves_npz"], lambda handle: np.savez_compressed(handle, **result.curves.arrays(""))
    )
    document = {
        "final": result.final.summary(),
        "evaluations": [ev.summary() for ev in result.evaluations],
        "path_used": result.path_used,
        "episodes": result.episodes,
        "n_states": int(result.q.shape[0]),
        "n_macros": int(result.q.shape[1]),
        "discretiser": spec,
        "fingerprint": setup.fingerprint,
        "training_wall_s": result.whole_wall_s,
        "ticks_per_s": result.ticks_per_s,
    }
    atomic_write_text(files["evaluation"], json.dumps(document, indent=2) + "\n")
    atomic_write_text(files["eval_path"], columns_csv(result.final.path))
    return files


__all__ = [
    "CHECKPOINT_NAME",
    "PATHS",
    "RESULT_NEUTRAL_KEYS",
    "TRAINING_KEYS",
    "Curves",
    "Decision",
    "EpisodeMetrics",
    "Evaluation",
    "Setup",
    "TrainingCallback",
    "TrainingInterrupted",
    "TrainingResult",
    "TrainingSettings",
    "build_simulator",
    "episode_seed",
    "evaluate",
    "evaluation_rng",
    "guided_episodes",
    "load_library",
    "prepare",
    "train",
]
