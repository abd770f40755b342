"""Training: episodes of macros, greedy evaluations, curves, checkpoints, resume.

:func:`train` is the execution stage's one entry point (``macrolab-train`` and the main job
call it). It builds every component from its config node and checks the inputs first (library
file, movement names, discretiser features, checkpoint), so a mistake costs nothing; then runs
``training.episodes`` episodes on the compiled path (numba, built-in simulator) when it can and
on the generic gymnasium path otherwise, calling ``callbacks`` with each episode's metrics.

Reproducibility: one ``numpy.random.Generator`` seeded by ``seed`` drives every exploration and
tie-breaking draw of training, on both paths, in the same order; each episode resets the
simulator with a seed derived from ``(seed, episode)``; each greedy evaluation uses a generator
derived from ``(seed, episodes done)``. A checkpoint holds the generator's exact state, so
resuming gives the result of the uninterrupted run.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from macrolab import registry
from macrolab.config import (
    check_training_resources,
    positive_int,
    positive_number,
    require_keys,
    to_container,
)
from macrolab.errors import ConfigError, DataFileError, MacrolabError
from macrolab.execution.checkpoint import (
    Checkpoint,
    check_against,
    check_fingerprint,
    load_checkpoint,
    restore_rng,
    save_checkpoint,
)
from macrolab.execution.executor import (
    EpisodeRecord,
    MacroArrays,
    MacroExecutor,
    pack_for_simulator,
)
from macrolab.execution.learners import Decision, TabularLearner
from macrolab.files import atomic_write_bytes, atomic_write_text, columns_csv, fingerprint
from macrolab.protocols import CONTEXT_PARAMETERS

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
        share = values["guide_share"]
        if isinstance(share, bool) or not isinstance(share, int | float) or not 0 <= share <= 1:
            raise ConfigError(f"training.guide_share must be a number in [0, 1], got {share!r}")
        values["guide_share"] = float(share)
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
        if not self.guide_share:  # unguided runs keep the fingerprint they had before the option
            del view["guide_share"]
        return view


@dataclass(frozen=True)
class EpisodeMetrics:
    """One training episode's metrics, handed to every callback (0-based ``episode``)."""

    episode: int
    ret: float
    section_time_s: float
    finished: bool
    off_track: bool
    truncated: bool
    decisions: int
    ticks: int
    epsilon: float
    macro_usage: np.ndarray

    def as_metrics(self, prefix: str = "train/") -> dict[str, float]:
        """Flat metric names for tracking (section time only when the episode finished)."""
        metrics = {
            f"{prefix}return": self.ret,
            f"{prefix}off_track": float(self.off_track),
            f"{prefix}finished": float(self.finished),
            f"{prefix}decisions": float(self.decisions),
            f"{prefix}epsilon": self.epsilon,
        }
        if self.finished:
            metrics[f"{prefix}section_time_s"] = self.section_time_s
        return metrics


@dataclass
class Evaluation:
    """A greedy run (epsilon 0, ties broken at random) after ``episode`` training episodes.

    ``path`` has per-tick columns ``time_s, x, y, progress_m, lateral_m, speed_mps, steer``
    (the state after each tick), for lateral deviation from the demonstrator's path and
    steering reversals per second.
    """

    episode: int
    section_time_s: float
    completed: bool
    off_track: bool
    ret: float
    ticks: int
    decisions: int
    macros: list[int]
    path: dict[str, np.ndarray] = field(repr=False)

    def summary(self) -> dict[str, Any]:
        """JSON-ready fields (no path)."""
        return {
            "episode": self.episode,
            "section_time_s": None if math.isnan(self.section_time_s) else self.section_time_s,
            "completed": self.completed,
            "off_track": self.off_track,
            "return": self.ret,
            "ticks": self.ticks,
            "decisions": self.decisions,
            "macros": self.macros,
        }

    def as_metrics(self, prefix: str = "eval/") -> dict[str, float]:
        metrics = {
            f"{prefix}completed": float(self.completed),
            f"{prefix}return": self.ret,
            f"{prefix}decisions": float(self.decisions),
        }
        if self.completed:
            metrics[f"{prefix}section_time_s"] = self.section_time_s
        return metrics


@dataclass
class Curves:
    """Per-episode training curves (index = episode)."""

    ret: np.ndarray
    section_time_s: np.ndarray
    finished: np.ndarray
    off_track: np.ndarray
    truncated: np.ndarray
    decisions: np.ndarray
    ticks: np.ndarray
    epsilon: np.ndarray
    macro_usage: np.ndarray

    FIELDS = (
        "ret",
        "section_time_s",
        "finished",
        "off_track",
        "truncated",
        "decisions",
        "ticks",
        "epsilon",
        "macro_usage",
    )

    @classmethod
    def empty(cls, episodes: int, n_macros: int) -> Curves:
        return cls(
            ret=np.zeros(episodes),
            section_time_s=np.full(episodes, np.nan),
            finished=np.zeros(episodes, bool),
            off_track=np.zeros(episodes, bool),
            truncated=np.zeros(episodes, bool),
            decisions=np.zeros(episodes, np.int64),
            ticks=np.zeros(episodes, np.int64),
            epsilon=np.zeros(episodes),
            macro_usage=np.zeros((episodes, n_macros), np.int64),
        )

    def grown(self, episodes: int) -> Curves:
        """A copy with room for ``episodes`` (a resumed run may train longer)."""
        out = Curves.empty(episodes, self.macro_usage.shape[1])
        n = min(episodes, len(self.ret))
        for name in self.FIELDS:
            getattr(out, name)[:n] = getattr(self, name)[:n]
        return out

    def truncated_to(self, episodes: int) -> Curves:
        return Curves(**{name: getattr(self, name)[:episodes].copy() for name in self.FIELDS})

    def metrics(self, episode: int) -> EpisodeMetrics:
        return EpisodeMetrics(
            episode=episode,
            ret=float(self.ret[episode]),
            section_time_s=float(self.section_time_s[episode]),
            finished=bool(self.finished[episode]),
            off_track=bool(self.off_track[episode]),
            truncated=bool(self.truncated[episode]),
            decisions=int(self.decisions[episode]),
            ticks=int(self.ticks[episode]),
            epsilon=float(self.epsilon[episode]),
            macro_usage=self.macro_usage[episode].copy(),
        )

    def arrays(self, prefix: str = "curves__") -> dict[str, np.ndarray]:
        return {prefix + name: getattr(self, name) for name in self.FIELDS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "curves__") -> Curves:
        return cls(**{name: np.array(arrays[prefix + name]) for name in cls.FIELDS})

    def to_csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(
            ["episode", "return", "section_time_s", "finished", "off_track", "truncated",
             "decisions", "ticks", "epsilon"]
        )  # fmt: skip
        for e in range(len(self.ret)):
            time_s = "" if math.isnan(self.section_time_s[e]) else f"{self.section_time_s[e]:.4f}"
            writer.writerow(
                [e, f"{self.ret[e]:.6g}", time_s, int(self.finished[e]), int(self.off_track[e]),
                 int(self.truncated[e]), int(self.decisions[e]), int(self.ticks[e]),
                 f"{self.epsilon[e]:.6g}"]
            )  # fmt: skip
        return buffer.getvalue()


@dataclass
class TrainingResult:
    """What :func:`train` returns (and writes to ``out_dir``).

    Attributes:
        q: float64[n_states, n_macros], the learnt Q-table.
        visits: int64[n_states, n_macros], updates per (state, macro).
        curves: per-episode curves.
        evaluations: the greedy evaluations, every ``eval_every`` episodes and at the end.
        final: the last evaluation (after all episodes).
        path_used: ``compiled`` or ``generic``.
        discretiser: the (fitted) discretiser; ``discretiser.describe(state)`` reads a state.
        episodes: episodes trained in total.
        wall_s: wall-clock seconds of training in this call (not counting evaluation).
        ticks_per_s: simulated ticks per wall-clock second of training in this call.
        files: name -> path of what was written to ``out_dir``.
        guided: bool[episodes], the episodes that drove the guide (``training.guide_share``),
            not the learner's choices.
    """

    q: np.ndarray
    visits: np.ndarray
    curves: Curves
    evaluations: list[Evaluation]
    final: Evaluation
    path_used: str
    discretiser: Any
    episodes: int
    wall_s: float
    ticks_per_s: float
    files: dict[str, Path] = field(default_factory=dict)
    guided: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))


EpisodeCallback = Callable[[EpisodeMetrics], None]
EvaluationCallback = Callable[[Evaluation], None]


@dataclass
class Setup:
    """Everything built and checked before any work."""

    env: gym.Env
    macros: MacroArrays
    discretiser: Any
    reward: Any
    learner: TabularLearner
    settings: TrainingSettings
    seed: int
    fingerprint: dict[str, str]
    max_episode_ticks: int
    configs: dict[str, Any]
    checkpoint: Checkpoint | None = None
    guide: np.ndarray | None = None  # int64 macro sequence of guided episodes (guide_share > 0)


def episode_seed(seed: int, episode: int, *stream: int) -> int:
    """The simulator reset seed of one training episode (independent of where a run resumed)."""
    entropy = [seed, *stream, episode]
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint32)[0])


GUIDE_STREAM = 0x6D1DE  # episode_seed stream of the guided-episode draws


def guided_episodes(seed: int, first: int, count: int, share: float) -> np.ndarray:
    """Which of episodes ``first .. first+count-1`` drive the guide (independent of resumes)."""
    if share <= 0.0:
        return np.zeros(count, dtype=np.bool_)
    draws = [episode_seed(seed, e, GUIDE_STREAM) / 2.0**32 for e in range(first, first + count)]
    return np.asarray(draws) < share


def guide_sequence(setup: Setup) -> np.ndarray:
    """The macro sequence guided episodes drive: the fastest stationary one a search finds.

    Stationary: it runs the same macro every time it is in the same learner state, so a
    greedy policy can follow it, and Monte Carlo learns its returns as they are
    (``library_search.best_beam_search`` with ``state_code``).

    Raises:
        ConfigError: the simulator is not the built-in one (the search copies its states).
        MacrolabError: the search found no sequence that finishes the section.
    """
    # The search lives with the experiment's "what the macros allow" metric.
    from macrolab.execution.library_search import best_beam_search, learner_state_code

    code = learner_state_code(setup.env, setup.discretiser)
    if code is None:
        raise ConfigError(
            "training.guide_share needs the built-in track_driving simulator (the guide's search "
            f"copies its states), not {type(setup.env.unwrapped).__name__}"
        )
    found = best_beam_search(
        setup.env, setup.macros, max_time_s=setup.settings.max_episode_s, state_code=code
    )
    if found is None or found.section_time_s is None:
        raise MacrolabError(
            "training.guide_share: the guide's search found no macro sequence a policy over "
            "these states can drive to the end of the section; set training.guide_share=0"
        )
    return np.asarray(found.macros, dtype=np.int64)


def evaluation_rng(seed: int, episodes_done: int) -> np.random.Generator:
    """The tie-breaking generator of the greedy evaluation after ``episodes_done`` episodes."""
    return np.random.default_rng([seed, 0x5EED_E7A1, episodes_done])


def load_library(library: Any) -> Any:
    """A ``MacroLibrary`` from a library object or a file path (one-line errors for bad files)."""
    if isinstance(library, str | Path):
        from macrolab.generation.library import MacroLibrary

        return MacroLibrary.load(library)
    return library


def build_simulator(simulator: gym.Env | Mapping[str, Any]) -> gym.Env:
    if isinstance(simulator, gym.Env):
        return simulator
    return registry.build("simulator", to_container(simulator))


def prepare(
    *,
    simulator: gym.Env | Mapping[str, Any],
    discretiser: Mapping[str, Any],
    reward: Mapping[str, Any],
    learner: Mapping[str, Any],
    training: Mapping[str, Any] | None,
    library: Any,
    seed: int,
) -> Setup:
    """Build and check every part; raise one-line user errors before any episode runs."""
    configs = {
        "discretiser": to_container(discretiser),
        "reward": to_container(reward),
        "learner": to_container(learner),
        "training": to_container(training) if training is not None else {},
    }
    settings = TrainingSettings.from_config(configs["training"])
    for kind in ("discretiser", "reward", "learner"):
        registry.check_config(kind, configs[kind], supplied=CONTEXT_PARAMETERS[kind])
    library_source = library if isinstance(library, str | Path) else "macro library"
    library = load_library(library)
    checkpoint = load_checkpoint(settings.resume) if settings.resume else None
    env = build_simulator(simulator)
    base = env.unwrapped
    movement_names = tuple(getattr(base, "movement_names", ()))
    feature_names = tuple(getattr(base, "feature_names", ()))
    if not movement_names or not feature_names:
        raise ConfigError(
            f"simulator {type(base).__name__} does not expose movement_names and feature_names "
            "(the simulator interface the executor needs)"
        )
    macros = pack_for_simulator(library, movement_names, source=library_source)
    section = getattr(base, "section_length_m", None)
    from macrolab.simulators.common import track_scales

    disc = registry.build(
        "discretiser",
        configs["discretiser"],
        feature_names=feature_names,
        section_length_m=None if section is None else float(section),
        track_scales=track_scales(env),
    )
    rew = registry.build(
        "reward",
        configs["reward"],
        section_length_m=None if section is None else float(section),
    )
    rows = getattr(disc, "n_tile_states", None)  # the Q-table's rows: one table per tiling
    rows = rows * int(getattr(disc, "tilings", 1)) if rows else getattr(disc, "n_states", 1)
    check_training_resources(settings.episodes, macros.n_macros, int(rows or 1))
    tick_s = float(getattr(base, "tick_ms", 20)) / 1000.0
    max_ticks = max(1, int(round(settings.max_episode_s / tick_s)))
    _warn_if_crash_pays(rew, settings.max_episode_s)
    simulator_config = (
        to_container(simulator) if isinstance(simulator, Mapping) else _env_identity(env)
    )
    config_hashes = {
        "simulator": fingerprint(simulator_config),
        "discretiser": fingerprint(configs["discretiser"]),
        "reward": fingerprint(configs["reward"]),
        "learner": fingerprint(configs["learner"]),
        "training": fingerprint(settings.fingerprint_view()),
        "macros": fingerprint([macros.movements, macros.ticks, macros.offsets]),
        "seed": fingerprint(int(seed)),
    }
    if checkpoint is not None:
        check_fingerprint(settings.resume, checkpoint, config_hashes)
        if getattr(disc, "needs_fit", False):
            _load_discretiser_spec(settings.resume, disc, checkpoint.header.get("discretiser"))
    configs["simulator"] = simulator_config
    # The learner is built once the discretiser is fitted (its state count may change).
    setup = Setup(
        env=env,
        macros=macros,
        discretiser=disc,
        reward=rew,
        learner=None,  # type: ignore[arg-type]
        settings=settings,
        seed=int(seed),
        fingerprint=config_hashes,
        max_episode_ticks=max_ticks,
        configs=configs,
        checkpoint=checkpoint,
    )
    return setup


def _load_discretiser_spec(path: Any, disc: Any, spec: Any) -> None:
    """Restore a fitted discretiser from a checkpoint; a damaged spec is one line."""
    try:
        if not isinstance(spec, dict):
            raise TypeError(spec)
        disc.load_spec(spec)
    except (TypeError, ValueError, KeyError, IndexError) as error:
        raise DataFileError(
            path, f"its fitted discretiser (header 'discretiser') does not fit: {error}"
        ) from None


def _env_identity(env: gym.Env) -> dict[str, Any]:
    """What identifies a built simulator's configuration across processes (for fingerprints).

    Its class, its plain public settings, and its compiled arrays where it has them.
    """
    base = env.unwrapped
    identity: dict[str, Any] = {"class": f"{type(base).__module__}.{type(base).__qualname__}"}
    for key, value in sorted(vars(base).items()):
        if key.startswith("_"):
            continue
        if isinstance(value, bool | int | float | str | type(None)):
            identity[key] = value
        elif isinstance(value, tuple) and all(isinstance(v, int | float | str) for v in value):
            identity[key] = list(value)
        elif isinstance(value, np.ndarray) and value.size < 100_000 and key != "state":
            identity[key] = value
    if hasattr(base, "compiled_arrays"):
        identity["compiled_arrays"] = list(base.compiled_arrays())
    return identity


def _warn_if_crash_pays(reward: Any, max_episode_s: float) -> None:
    cost = getattr(reward, "time_cost_per_s", None)
    penalty = getattr(reward, "off_track_penalty", None)
    if cost and penalty is not None and penalty <= cost * max_episode_s:
        warnings.warn(
            f"reward.off_track_penalty ({penalty}) <= time_cost_per_s x training.max_episode_s "
            f"({cost * max_episode_s}): a slow finish can score below leaving the track",
            stacklevel=3,
        )


def _check_plugins(setup: Setup, kinds: Sequence[str]) -> None:
    """Run the conformance check of each plugin component among ``kinds`` (built-ins are
    tested by the suite), so a broken plugin stops in one line before training."""
    from macrolab import protocols

    def name_of(kind: str) -> str | None:
        node = setup.configs[kind]  # a simulator given as an env has no registered name
        name = node.get("name") if isinstance(node, Mapping) else None
        return name if isinstance(name, str) and registry.is_plugin(kind, name) else None

    def observations() -> np.ndarray:
        observation, _ = setup.env.reset(seed=setup.seed)
        seen = [np.asarray(observation)]
        idle = np.zeros(setup.env.action_space.shape, dtype=np.float32)
        for _ in range(20):
            observation, _, terminated, truncated, _ = setup.env.step(idle)
            seen.append(np.asarray(observation))
            if terminated or truncated:
                break
        return np.stack(seen)

    checks = {
        "simulator": lambda: protocols.check_simulator(setup.env, seed=setup.seed),
        "reward": lambda: protocols.check_reward(setup.reward, setup.env, seed=setup.seed),
        "discretiser": lambda: protocols.check_discretiser(setup.discretiser, observations()),
        "learner": lambda: protocols.check_learner(
            lambda **shape: registry.build("learner", setup.configs["learner"], **shape)
        ),
    }
    for kind in kinds:
        name = name_of(kind)
        if name is not None:
            protocols.plugin_checked(kind, name, checks[kind])


def _fit_discretiser(setup: Setup) -> None:
    """Fit a discretiser that needs samples (quantile bins) before learning starts."""
    disc = setup.discretiser
    if not getattr(disc, "needs_fit", False):
        return
    samples = None
    if getattr(disc, "demonstrations", None):
        samples = _demonstration_samples(disc.demonstrations, disc.fitted_bins)
    if samples is None:
        samples = _random_rollout_samples(setup, disc.fit_episodes)
    disc.fit(samples)


def _demonstration_samples(path: str, names: Mapping[str, int]) -> dict[str, np.ndarray]:
    """Per-tick values of the fitted features from a demonstration file (every race, lap)."""
    from macrolab.demonstrations.demofile import load_demo

    demo = load_demo(path)
    samples: dict[str, list[np.ndarray]] = {name: [] for name in names}
    for race in demo.races:
        for name in names:
            if name not in race.states:
                recorded = ", ".join(sorted(race.states)) or "none"
                raise ConfigError(
                    f"discretiser.quantile: the demonstration file {path} has no per-tick "
                    f"{name!r} (it records: {recorded}); give {name} fixed edges or fit on "
                    "rollouts (demonstrations: null)"
                )
            samples[name].append(np.asarray(race.states[name], dtype=np.float64))
    return {name: np.concatenate(values) for name, values in samples.items()}


def _random_rollout_samples(setup: Setup, episodes: int) -> dict[str, np.ndarray]:
    """Observations at the decision points of uniformly random macro rollouts."""
    seen: list[np.ndarray] = []

    def record(observation: np.ndarray) -> int:
        seen.append(np.asarray(observation, dtype=np.float64))
        return 0

    executor = MacroExecutor(
        setup.env,
        setup.macros,
        record,
        setup.reward,
        max_episode_ticks=setup.max_episode_ticks,
    )
    rng = np.random.default_rng([setup.seed, 0xF17])
    k = setup.macros.n_macros
    for e in range(episodes):
        executor.run_episode(
            lambda _s: min(int(rng.random() * k), k - 1), seed=episode_seed(setup.seed, e, 0xF17)
        )
    observations = np.stack(seen)
    names = setup.discretiser.feature_names
    return {name: observations[:, names.index(name)] for name in setup.discretiser.features}


def _build_learner(setup: Setup) -> TabularLearner:
    """The learner, over one table per grid when the discretiser has several tilings."""
    disc = setup.discretiser
    tilings = int(getattr(disc, "tilings", 1))
    rows = disc.n_states if tilings == 1 else tilings * int(disc.n_tile_states)
    learner = registry.build(
        "learner", setup.configs["learner"], n_states=rows, n_macros=setup.macros.n_macros
    )
    if tilings > 1:
        if not isinstance(learner, TabularLearner):
            raise ConfigError(
                f"learner {setup.configs['learner'].get('name')!r} cannot learn over "
                f"discretiser.tilings={tilings} (only TabularLearner subclasses can)"
            )
        learner.use_tilings(tilings, int(disc.n_tile_states))
    return learner


class GenericRunner:
    """Runs training episodes through the generic executor (any gymnasium simulator)."""

    name = "generic"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self.executor = MacroExecutor(
            setup.env,
            setup.macros,
            setup.discretiser,
            setup.reward,
            gamma=setup.learner.gamma,
            max_episode_ticks=setup.max_episode_ticks,
        )
        self.block_episodes = 1

    def run(
        self,
        first: int,
        count: int,
        epsilons: np.ndarray,
        rng: np.random.Generator,
        curves: Curves,
        guided: np.ndarray,
    ) -> int:
        """Run episodes ``first .. first+count-1`` into ``curves``; return ticks simulated.

        ``guided[i]``: episode ``first + i`` drives ``setup.guide`` (then the learner's choice,
        should the guide end before the episode does).
        """
        learner = self.setup.learner
        start_episode = getattr(learner, "start_episode", None)  # optional in the protocol
        ticks = 0
        for i in range(count):
            e = first + i
            epsilon = float(epsilons[i])
            if start_episode is not None:
                start_episode()

            def choose(state: int, eps: float = epsilon) -> int:
                return learner.choose(state, rng, eps)

            if guided[i]:
                choose = _following(self.setup.guide, choose)
            record = self.executor.run_episode(
                choose, seed=episode_seed(self.setup.seed, e), on_decision=learner.observe
            )
            learner.end_episode(record.decisions)
            _store(curves, e, record, epsilon)
            ticks += record.ticks
        return ticks


def _following(sequence: Any, then: Callable[[int], int]) -> Callable[[int], int]:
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


def make_runner(setup: Setup) -> Any:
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


def evaluate(setup: Setup, episodes_done: int) -> Evaluation:
    """One greedy episode (epsilon 0, random tie-breaking), recording the per-tick path."""
    executor = MacroExecutor(
        setup.env,
        setup.macros,
        setup.discretiser,
        setup.reward,
        gamma=setup.learner.gamma,
        max_episode_ticks=setup.max_episode_ticks,
    )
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


@contextlib.contextmanager
def _stop_on_sigint() -> Iterator[dict[str, bool]]:
    """Turn Ctrl-C into a flag the loop checks between episodes (state stays consistent)."""
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        if flag["stop"]:  # a second Ctrl-C: stop now
            raise KeyboardInterrupt
        flag["stop"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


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
    callbacks: Sequence[EpisodeCallback] = (),
    evaluation_callbacks: Sequence[EvaluationCallback] = (),
) -> TrainingResult:
    """Learn which macro to run where; see the module doc and ``docs/execution.md``.

    Args:
        simulator: the ``simulator`` config node (or a built gymnasium env).
        discretiser, reward, learner: their config nodes (``name`` plus parameters).
        training: the ``training`` node (:class:`TrainingSettings`).
        library: a ``MacroLibrary`` or the path of a library file.
        seed: seeds every random draw of the run.
        out_dir: where checkpoints and results are written (nothing is written when None).
        callbacks: called with each episode's :class:`EpisodeMetrics`, in episode order.
        evaluation_callbacks: called with each greedy :class:`Evaluation`.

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
    settings = setup.settings
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    _check_plugins(setup, ("simulator", "reward"))
    _fit_discretiser(setup)
    setup.learner = _build_learner(setup)
    _check_plugins(setup, ("discretiser", "learner"))
    if settings.guide_share > 0:
        setup.guide = guide_sequence(setup)
    guided = guided_episodes(setup.seed, 0, settings.episodes, settings.guide_share)
    rng = np.random.default_rng(setup.seed)
    curves = Curves.empty(settings.episodes, setup.macros.n_macros)
    evaluations: list[Evaluation] = []
    start = 0
    if setup.checkpoint is not None:
        start, curves, evaluations = _restore(setup, rng, curves)
    runner = make_runner(setup)
    checkpoint_path = out / CHECKPOINT_NAME if out is not None else None
    ticks_done, wall = 0, 0.0
    e = start
    with (
        _stop_on_sigint() as stop,
        tqdm(
            total=settings.episodes,
            initial=start,
            disable=None if settings.progress else True,  # None: none off a terminal
            desc=f"train ({runner.name})",
            unit="ep",
            dynamic_ncols=True,
        ) as bar,
    ):
        while e < settings.episodes:
            end = min(
                settings.episodes,
                _next_multiple(e, settings.eval_every),
                _next_multiple(e, settings.checkpoint_every),
                e + runner.block_episodes,
            )
            epsilons = setup.learner.epsilon.values(e, end - e)
            began = time.perf_counter()
            ticks_done += runner.run(e, end - e, epsilons, rng, curves, guided[e:end])
            wall += time.perf_counter() - began
            for episode in range(e, end):
                metrics = curves.metrics(episode)
                for callback in callbacks:
                    callback(metrics)
            bar.update(end - e)
            e = end
            if e % settings.eval_every == 0 and e < settings.episodes:
                evaluation = evaluate(setup, e)
                evaluations.append(evaluation)
                for callback in evaluation_callbacks:
                    callback(evaluation)
                bar.set_postfix_str(_eval_postfix(evaluation))
            checkpoint_due = e % settings.checkpoint_every == 0 or e == settings.episodes
            if checkpoint_path is not None and (checkpoint_due or stop["stop"]):
                _save(setup, checkpoint_path, e, rng, curves, evaluations)
            if stop["stop"] and e < settings.episodes:
                if checkpoint_path is None:
                    raise KeyboardInterrupt
                raise TrainingInterrupted(checkpoint_path, e)
    final = evaluate(setup, settings.episodes)
    evaluations.append(final)
    for callback in evaluation_callbacks:
        callback(final)
    result = TrainingResult(
        q=setup.learner.q.copy(),
        visits=setup.learner.visits.copy(),
        curves=curves,
        evaluations=evaluations,
        final=final,
        path_used=runner.name,
        discretiser=setup.discretiser,
        episodes=settings.episodes,
        wall_s=wall,
        ticks_per_s=ticks_done / wall if wall > 0 else float("nan"),
        guided=guided,
    )
    if out is not None:
        result.files = write_results(out, setup, result)
        if checkpoint_path is not None and settings.keep_checkpoint:
            result.files["checkpoint"] = checkpoint_path
        elif checkpoint_path is not None:  # finished: the results hold all it had to resume
            checkpoint_path.unlink(missing_ok=True)
    return result


def _next_multiple(e: int, every: int) -> int:
    return (e // every + 1) * every


def _eval_postfix(evaluation: Evaluation) -> str:
    if evaluation.completed:
        return f"eval {evaluation.section_time_s:.3f} s"
    return "eval off-track" if evaluation.off_track else "eval unfinished"


def _restore(
    setup: Setup, rng: np.random.Generator, curves: Curves
) -> tuple[int, Curves, list[Evaluation]]:
    checkpoint = setup.checkpoint
    assert checkpoint is not None
    start = checkpoint.episode
    expected = {
        **setup.learner.state_dict(),
        **Curves.empty(start, setup.macros.n_macros).arrays(),
    }
    check_against(
        setup.settings.resume,
        checkpoint,
        expected,
        episodes=setup.settings.episodes,
        n_macros=setup.macros.n_macros,
    )
    if start > setup.settings.episodes:
        raise ConfigError(
            f"training.episodes={setup.settings.episodes} is fewer than the {start} episodes "
            f"already in checkpoint {setup.settings.resume}"
        )
    restore_rng(setup.settings.resume, rng, checkpoint.rng_state)
    setup.learner.load_state_dict(checkpoint.arrays)
    saved = Curves.from_arrays(checkpoint.arrays)
    evaluations = [
        Evaluation(
            episode=int(item["episode"]),
            section_time_s=float("nan")
            if item["section_time_s"] is None
            else item["section_time_s"],
            completed=bool(item["completed"]),
            off_track=bool(item["off_track"]),
            ret=float(item["return"]),
            ticks=int(item["ticks"]),
            decisions=int(item["decisions"]),
            macros=list(item["macros"]),
            path={},
        )
        for item in checkpoint.header.get("evaluations", [])
    ]
    settings = setup.settings
    done = {evaluation.episode for evaluation in evaluations}
    if 0 < start < settings.episodes and start % settings.eval_every == 0 and start not in done:
        # a finished run's checkpoint is saved before its final evaluation: continued with more
        # episodes, the run owes the periodic one an uninterrupted run makes here (its own rng)
        evaluations.append(evaluate(setup, start))
    return start, saved.truncated_to(start).grown(settings.episodes), evaluations


def _save(
    setup: Setup,
    path: Path,
    episode: int,
    rng: np.random.Generator,
    curves: Curves,
    evaluations: list[Evaluation],
) -> None:
    save_checkpoint(
        path,
        episode=episode,
        fingerprint=setup.fingerprint,
        rng_state=rng.bit_generator.state,
        arrays={**setup.learner.state_dict(), **curves.truncated_to(episode).arrays()},
        header={
            "discretiser": setup.discretiser.spec() if hasattr(setup.discretiser, "spec") else {},
            "evaluations": [ev.summary() for ev in evaluations],
        },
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
    disc = setup.discretiser
    spec = disc.spec() if hasattr(disc, "spec") else {}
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
        "training_wall_s": result.wall_s,
        "ticks_per_s": result.ticks_per_s,
    }
    atomic_write_text(files["evaluation"], json.dumps(document, indent=2) + "\n")
    atomic_write_text(files["eval_path"], columns_csv(result.final.path))
    return files


__all__ = [
    "Curves",
    "Decision",
    "EpisodeMetrics",
    "Evaluation",
    "TrainingInterrupted",
    "TrainingResult",
    "TrainingSettings",
    "evaluate",
    "prepare",
    "train",
]
