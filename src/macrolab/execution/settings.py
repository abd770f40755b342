"""The ``training`` config node, checked once (:class:`TrainingSettings`), and its constants.

Why a module of its own: the training loop, the callbacks, the experiment's pre-flight check and
the wrappers all read these settings; none of them needs the loop to read them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from macrolab.config import (
    check_training_resources,
    is_number,
    positive_int,
    positive_number,
    require_keys,
)
from macrolab.errors import ConfigError

PATHS = ("auto", "compiled", "generic")
TRAINING_KEYS = {
    "episodes",
    "eval_every",
    "checkpoint_every",
    "max_episode_s",
    "path",
    "progress",
    "resume",
    "block_episodes",
    "guide_share",
    "exploring_starts",
    "keep_checkpoint",
}
#: Training keys that do not change the learning result (left out of the fingerprint).
RESULT_NEUTRAL_KEYS = (
    "episodes",
    "eval_every",
    "checkpoint_every",
    "path",
    "progress",
    "resume",
    "block_episodes",
    "keep_checkpoint",
)
CHECKPOINT_NAME = "checkpoint.npz"


class TrainingInterrupted(Exception):
    """Training stopped on Ctrl-C after saving a checkpoint (the message says how to resume).

    Not a user error: apps print the message and exit with status 130, like an interrupt.
    """

    def __init__(self, checkpoint: Path, episode: int) -> None:
        super().__init__(
            f"interrupted after episode {episode}; checkpoint saved to {checkpoint} "
            f"(continue with training.resume={checkpoint})"
        )
        self.checkpoint = checkpoint
        self.episode = episode


@dataclass(frozen=True)
class TrainingSettings:
    """The ``training`` config node, checked.

    Attributes:
        episodes: learning episodes (the paper: 8,000).
        eval_every: a greedy evaluation every this many episodes (and always at the end).
        checkpoint_every: a checkpoint every this many episodes (and at the end, and on Ctrl-C).
        max_episode_s: simulated time limit of one episode; cuts the running macro.
        path: ``auto`` (compiled when possible), ``compiled`` or ``generic``.
        progress: show a progress bar.
        resume: a checkpoint file to continue from, or None.
        block_episodes: episodes per call into the compiled loop (Ctrl-C is noticed between).
        guide_share: the share of training episodes that drive the guide (0: none, the paper's
            method): the fastest macro sequence a search finds that a policy over the learner's
            states can follow (docs/experiment.md, "Guided exploration").
        exploring_starts: the share of training episodes that start part-way along the section
            (0: none, the paper's method), at a pose the simulator draws (its ``sample_start``;
            Sutton and Barto's exploring starts, docs/execution.md); guided episodes and the
            greedy evaluations start on the line.
        keep_checkpoint: keep ``checkpoint.npz`` after a run that finished all its episodes
            (to continue it with more); an interrupted run always keeps it.
    """

    episodes: int = 8000
    eval_every: int = 500
    checkpoint_every: int = 500
    max_episode_s: float = 60.0
    path: str = "auto"
    progress: bool = True
    resume: str | None = None
    block_episodes: int = 100
    guide_share: float = 0.0
    exploring_starts: float = 0.0
    keep_checkpoint: bool = False

    @classmethod
    def from_config(cls, node: Mapping[str, Any] | None) -> TrainingSettings:
        node = dict(node or {})
        require_keys(node, TRAINING_KEYS, where="training")
        defaults = cls()
        values = {key: node.get(key, getattr(defaults, key)) for key in TRAINING_KEYS}
        for key in ("episodes", "eval_every", "checkpoint_every", "block_episodes"):
            positive_int(values, key, where="training")
        check_training_resources(values["episodes"])  # before anything is made
        positive_number(values, "max_episode_s", where="training")
        for key in ("guide_share", "exploring_starts"):
            share = values[key]
            if not is_number(share) or not 0 <= share <= 1:
                raise ConfigError(f"training.{key} must be a number in [0, 1], got {share!r}")
            values[key] = float(share)
        if not isinstance(values["keep_checkpoint"], bool):
            raise ConfigError(
                f"training.keep_checkpoint must be true or false, got {values['keep_checkpoint']!r}"
            )
        if values["path"] not in PATHS:
            raise ConfigError(
                f"training.path must be one of {', '.join(PATHS)}, got {values['path']!r}"
            )
        if values["resume"] in ("", "null", "None"):
            values["resume"] = None
        return cls(**values)

    def fingerprint_view(self) -> dict[str, Any]:
        view = {
            key: getattr(self, key)
            for key in sorted(TRAINING_KEYS)
            if key not in RESULT_NEUTRAL_KEYS
        }
        for key in ("guide_share", "exploring_starts"):
            if not view[key]:  # runs without keep the fingerprint they had before the option
                del view[key]
        return view
