"""The greedy evaluation: one episode at epsilon 0, ties broken at random, its path recorded.

Why a module of its own: the periodic-evaluation callback, the loop's final evaluation, a
resume's back-filled one and the TORCS plugin's replays all run the same function.
"""

from __future__ import annotations

from macrolab.execution.results import Evaluation
from macrolab.execution.setup import Setup, episode_seed, evaluation_rng, make_executor


def evaluate(setup: Setup, episodes_done: int, *, path: str = "generic") -> Evaluation:
    """One greedy episode (epsilon 0, random tie-breaking), recording the per-tick path.

    ``path="compiled"`` (for a setup the compiled runner takes) runs it in numba, with the
    same result (:mod:`~macrolab.execution.compiled_evaluation`).
    """
    if path == "compiled":
        from macrolab.execution.compiled_evaluation import evaluate_compiled

        return evaluate_compiled(setup, episodes_done)
    executor = make_executor(setup)
    rng = evaluation_rng(setup.seed, episodes_done)
    learner = setup.learner
    record = executor.run_episode(
        lambda s: learner.greedy(s, rng),
        seed=episode_seed(setup.seed, episodes_done),
        record_path=True,
    )
    return Evaluation(
        episode=episodes_done,
        section_time_s=record.section_time_s,
        completed=record.finished,
        off_track=record.off_track,
        ret=record.ret,
        ticks=record.ticks,
        decisions=len(record.decisions),
        macros=[d.macro for d in record.decisions],
        path=record.path or {},
    )
