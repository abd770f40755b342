"""MLflow logging during training, as a training callback (absent with ``tracking=none``).

Why a callback: the greedy evaluations are logged as they happen (``eval/progress_*`` at their
episode), and the curves once training ends, from the same hooks every other callback uses;
the job (or ``macrolab-train``) adds it only when it has an MLflow run. A module of its own so
that importing :mod:`.tracking` (the report, the Hydra callback) does not import training.
"""

from __future__ import annotations

import math

import numpy as np

from macrolab.execution.callbacks import TrainingCallback, TrainingState
from macrolab.execution.results import Evaluation
from macrolab.experiment import tracking as tr


class MLflowCallback(TrainingCallback):
    """Logs each greedy evaluation (``eval/progress_section_time_s``, ``eval/progress_completed``
    at its episode) and, at the end, the curves at :data:`~.tracking.CURVE_POINTS` points
    (``train/return``, ``train/off_track``, ``train/section_time_s``) into ``tracker``'s run.

    A resumed run logs the evaluations its checkpoint holds too, and its curves hold the
    episodes before the checkpoint: the run looks as the uninterrupted one would.
    """

    order = 30

    def __init__(self, tracker: tr.JobTracker) -> None:
        self.tracker = tracker
        self.logged: set[int] = set()

    def on_training_start(self, state: TrainingState) -> None:
        for restored in state.evaluations:  # from a checkpoint
            self.on_evaluation(restored)

    def on_evaluation(self, evaluation: Evaluation) -> None:
        episode = int(evaluation.episode)
        if episode in self.logged:
            return
        self.logged.add(episode)
        self.tracker.log_metric(
            "eval/progress_section_time_s",
            evaluation.section_time_s if evaluation.completed else math.nan,
            episode,
            missing="logged only at the evaluations that finished",
        )
        self.tracker.log_metric("eval/progress_completed", float(evaluation.completed), episode)

    def on_training_end(self, state: TrainingState) -> None:
        curves = state.curves
        self.tracker.log_curve(tr.TRAIN_RETURN, curves.ret)
        self.tracker.log_curve(tr.TRAIN_OFF_TRACK, curves.off_track.astype(np.float64))
        self.tracker.log_curve(tr.TRAIN_SECTION_TIME, state.section_times())
