"""Everything training needs, built and checked in one phase (:func:`prepare` -> :class:`Setup`).

Why first: a user error (a library file, a movement name, a discretiser feature, a checkpoint
from another config, a broken plugin) stops the run in one line before any episode runs. The
seeds of every episode, guided draw and greedy evaluation are defined here too, so both
training paths and a resumed run derive them the same way.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab import registry
from macrolab.config import check_training_resources, to_container
from macrolab.errors import ConfigError, DataFileError, MacrolabError
from macrolab.execution.checkpoint import Checkpoint, check_fingerprint, load_checkpoint
from macrolab.execution.executor import MacroArrays, MacroExecutor, pack_for_simulator
from macrolab.execution.learners import TabularLearner
from macrolab.execution.settings import TrainingSettings
from macrolab.files import fingerprint
from macrolab.protocols import (
    CONTEXT_PARAMETERS,
    CrashCostReward,
    Discretiser,
    FittedDiscretiser,
    Learner,
    Reward,
    SpecifiedDiscretiser,
    TiledDiscretiser,
)
from macrolab.simulators.base import ExploringStartSimulator, StartPose


@dataclass(frozen=True)
class Setup:
    """Everything built and checked before any work (the discretiser fitted, the learner sized).

    Attributes:
        env: the simulator (any gymnasium env with the Simulator protocol's attributes).
        macros: the library packed in the simulator's movement order.
        discretiser, reward, learner: the built components.
        settings: the checked ``training`` node.
        seed: seeds every draw of the run.
        fingerprint: config part -> hash (checkpoints are checked against it).
        max_episode_ticks: ``training.max_episode_s`` in simulator ticks.
        configs: the plain config nodes the parts were built from.
        checkpoint: the checkpoint resumed from, if any.
        guide: int64 macro sequence of guided episodes (``training.guide_share`` > 0), or None.
    """

    env: gym.Env
    macros: MacroArrays
    discretiser: Discretiser
    reward: Reward
    learner: Learner
    settings: TrainingSettings
    seed: int
    fingerprint: dict[str, str]
    max_episode_ticks: int
    configs: dict[str, Any]
    checkpoint: Checkpoint | None = None
    guide: np.ndarray | None = None


def make_executor(setup: Setup) -> MacroExecutor:
    """The generic path's executor of a setup (training episodes and the greedy evaluation)."""
    return MacroExecutor(
        setup.env,
        setup.macros,
        setup.discretiser,
        setup.reward,
        gamma=setup.learner.gamma,
        max_episode_ticks=setup.max_episode_ticks,
    )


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


EXPLORING_STREAM = 0xE5_7A27  # the generator stream of the exploring-start draws


def exploring_starts(
    env: gym.Env, seed: int, first: int, count: int, share: float, guided: np.ndarray
) -> list[StartPose | None]:
    """Where each of episodes ``first .. first+count-1`` starts: None on the line, or a pose
    the simulator draws (``sample_start``) for a share ``share`` of them, the ``guided`` ones
    excepted; each episode's draws come from its own generator of ``(seed, episode)``, so the
    training stream is untouched and a resumed run draws the same."""
    if share <= 0.0:
        return [None] * count
    base = env.unwrapped
    assert isinstance(base, ExploringStartSimulator)  # prepare checked it
    starts: list[StartPose | None] = []
    for i, e in enumerate(range(first, first + count)):
        rng = np.random.default_rng([seed, EXPLORING_STREAM, e])
        draw = rng.random() < share and not guided[i]
        starts.append(base.sample_start(rng) if draw else None)
    return starts


def evaluation_rng(seed: int, episodes_done: int) -> np.random.Generator:
    """The tie-breaking generator of the greedy evaluation after ``episodes_done`` episodes."""
    return np.random.default_rng([seed, 0x5EED_E7A1, episodes_done])


def simulator_attr(env: gym.Env, name: str, default: Any = None) -> Any:
    """An attribute of the simulator under any wrappers (``default`` when it has none)."""
    try:
        return env.get_wrapper_attr(name)
    except AttributeError:
        return default


def tiling(discretiser: Discretiser) -> tuple[int, int]:
    """(tilings, cells per tiling): the protocol's optional tile coding, (1, n_states) without."""
    if isinstance(discretiser, TiledDiscretiser):
        return int(discretiser.tilings), int(discretiser.n_tile_states)
    return 1, int(discretiser.n_states)


def discretiser_spec(discretiser: Discretiser) -> dict[str, Any]:
    """The discretiser's optional ``spec()`` (written beside the Q-table), {} without one."""
    return discretiser.spec() if isinstance(discretiser, SpecifiedDiscretiser) else {}


def guide_sequence(
    env: gym.Env, discretiser: Discretiser, macros: MacroArrays, max_time_s: float
) -> np.ndarray:
    """The macro sequence guided episodes drive: the fastest stationary one a search finds.

    Stationary: it runs the same macro every time it is in the same learner state, so a
    greedy policy can follow it, and Monte Carlo learns its returns as they are
    (``library_search.best_beam_search`` with ``state_code``).

    Raises:
        ConfigError: the simulator is not the built-in one (the search copies its states).
        MacrolabError: the search found no sequence that finishes the section.
    """
    from macrolab.execution.library_search import best_beam_search, learner_state_code

    code = learner_state_code(env, discretiser)
    if code is None:
        raise ConfigError(
            "training.guide_share needs the built-in track_driving simulator (the guide's search "
            f"copies its states), not {type(env.unwrapped).__name__}"
        )
    found = best_beam_search(env, macros, max_time_s=max_time_s, state_code=code)
    if found is None or found.section_time_s is None:
        raise MacrolabError(
            "training.guide_share: the guide's search found no macro sequence a policy over "
            "these states can drive to the end of the section; set training.guide_share=0"
        )
    return np.asarray(found.macros, dtype=np.int64)


def load_library(library: Any) -> Any:
    """A ``MacroLibrary`` from a library object or a file path (one-line errors for bad files)."""
    if isinstance(library, str | Path):
        from macrolab.generation.library import MacroLibrary

        return MacroLibrary.load(library)
    return library


def build_simulator(simulator: gym.Env | Mapping[str, Any]) -> gym.Env:
    """The simulator: a built env as it is, or one built from its config node."""
    if isinstance(simulator, gym.Env):
        return simulator
    return registry.build("simulator", to_container(simulator))


@dataclass(frozen=True)
class _Parts:
    """What :func:`prepare` builds before fitting: the env and the components from config."""

    env: gym.Env
    macros: MacroArrays
    discretiser: Discretiser
    reward: Reward
    max_episode_ticks: int
    seed: int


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
    """Build and check every part, fit the discretiser, size the learner; one-line user errors
    before any episode runs."""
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
    parts = _build_parts(simulator, library, library_source, configs, settings, int(seed))
    configs["simulator"] = (
        to_container(simulator) if isinstance(simulator, Mapping) else _env_identity(parts.env)
    )
    hashes = _config_hashes(configs, settings, parts)
    if checkpoint is not None:
        check_fingerprint(settings.resume, checkpoint, hashes)
        if isinstance(parts.discretiser, FittedDiscretiser) and parts.discretiser.needs_fit:
            _load_discretiser_spec(
                settings.resume, parts.discretiser, checkpoint.header.get("discretiser")
            )
    _check_plugins(configs, parts, None, ("simulator", "reward"))
    _fit_discretiser(parts)  # a no-op for one restored from a checkpoint above
    built = _build_learner(parts.discretiser, configs["learner"], parts.macros.n_macros)
    _check_plugins(configs, parts, built, ("discretiser", "learner"))
    if settings.exploring_starts > 0 and not isinstance(
        parts.env.unwrapped, ExploringStartSimulator
    ):
        raise ConfigError(
            f"training.exploring_starts needs a simulator that can start part-way along its "
            f"section (sample_start, as track_driving has); {type(parts.env.unwrapped).__name__} "
            "cannot: set training.exploring_starts=0"
        )
    guide = None
    if settings.guide_share > 0:
        guide = guide_sequence(parts.env, parts.discretiser, parts.macros, settings.max_episode_s)
    return Setup(
        env=parts.env,
        macros=parts.macros,
        discretiser=parts.discretiser,
        reward=parts.reward,
        learner=built,
        settings=settings,
        seed=parts.seed,
        fingerprint=hashes,
        max_episode_ticks=parts.max_episode_ticks,
        configs=configs,
        checkpoint=checkpoint,
        guide=guide,
    )


def _build_parts(
    simulator: gym.Env | Mapping[str, Any],
    library: Any,
    library_source: Any,
    configs: Mapping[str, Any],
    settings: TrainingSettings,
    seed: int,
) -> _Parts:
    """The env, the packed macros, the discretiser and the reward, each checked."""
    env = build_simulator(simulator)
    movement_names = tuple(simulator_attr(env, "movement_names", ()))
    feature_names = tuple(simulator_attr(env, "feature_names", ()))
    if not movement_names or not feature_names:
        raise ConfigError(
            f"simulator {type(env.unwrapped).__name__} does not expose movement_names and "
            "feature_names (the simulator interface the executor needs)"
        )
    macros = pack_for_simulator(library, movement_names, source=library_source)
    section = simulator_attr(env, "section_length_m")
    section = None if section is None else float(section)
    from macrolab.simulators.common import track_scales

    disc = registry.build(
        "discretiser",
        configs["discretiser"],
        feature_names=feature_names,
        section_length_m=section,
        track_scales=track_scales(env),
    )
    rew = registry.build("reward", configs["reward"], section_length_m=section)
    tilings, cells = tiling(disc)
    rows = cells * tilings if tilings > 1 else disc.n_states  # one table per tiling
    check_training_resources(settings.episodes, macros.n_macros, int(rows or 1))
    tick_s = float(simulator_attr(env, "tick_ms", 20)) / 1000.0
    max_ticks = max(1, int(round(settings.max_episode_s / tick_s)))
    _warn_if_crash_pays(rew, settings.max_episode_s)
    return _Parts(env, macros, disc, rew, max_ticks, seed)


def _config_hashes(
    configs: Mapping[str, Any], settings: TrainingSettings, parts: _Parts
) -> dict[str, str]:
    """One hash per config part: what a checkpoint must match to be resumed."""
    macros = parts.macros
    return {
        "simulator": fingerprint(configs["simulator"]),
        "discretiser": fingerprint(configs["discretiser"]),
        "reward": fingerprint(configs["reward"]),
        "learner": fingerprint(configs["learner"]),
        "training": fingerprint(settings.fingerprint_view()),
        "macros": fingerprint([macros.movements, macros.ticks, macros.offsets]),
        "seed": fingerprint(int(parts.seed)),
    }


def _load_discretiser_spec(path: Any, disc: FittedDiscretiser, spec: Any) -> None:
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
    compiled_arrays = simulator_attr(env, "compiled_arrays")
    if compiled_arrays is not None:
        identity["compiled_arrays"] = list(compiled_arrays())
    return identity


def _warn_if_crash_pays(reward: Reward, max_episode_s: float) -> None:
    if not isinstance(reward, CrashCostReward):
        return
    cost, penalty = reward.time_cost_per_s, reward.off_track_penalty
    if cost and penalty is not None and penalty <= cost * max_episode_s:
        warnings.warn(
            f"reward.off_track_penalty ({penalty}) <= time_cost_per_s x training.max_episode_s "
            f"({cost * max_episode_s}): a slow finish can score below leaving the track",
            stacklevel=4,
        )


def _check_plugins(
    configs: Mapping[str, Any], parts: _Parts, learner: Learner | None, kinds: Sequence[str]
) -> None:
    """Run the conformance check of each plugin component among ``kinds`` (built-ins are
    tested by the suite), so a broken plugin stops in one line before training."""
    from macrolab import protocols

    env = parts.env

    def name_of(kind: str) -> str | None:
        node = configs[kind]  # a simulator given as an env has no registered name
        name = node.get("name") if isinstance(node, Mapping) else None
        return name if isinstance(name, str) and registry.is_plugin(kind, name) else None

    def observations() -> np.ndarray:
        observation, _ = env.reset(seed=parts.seed)
        seen = [np.asarray(observation)]
        idle = np.zeros(env.action_space.shape, dtype=np.float32)
        for _ in range(20):
            observation, _, terminated, truncated, _ = env.step(idle)
            seen.append(np.asarray(observation))
            if terminated or truncated:
                break
        return np.stack(seen)

    checks: dict[str, Callable[[], Any]] = {
        "simulator": lambda: protocols.check_simulator(env, seed=parts.seed),
        "reward": lambda: protocols.check_reward(parts.reward, env, seed=parts.seed),
        "discretiser": lambda: protocols.check_discretiser(parts.discretiser, observations()),
        "learner": lambda: protocols.check_learner(
            lambda **shape: registry.build("learner", configs["learner"], **shape)
        ),
    }
    for kind in kinds:
        name = name_of(kind)
        if name is not None:
            protocols.plugin_checked(kind, name, checks[kind])


def _fit_discretiser(parts: _Parts) -> None:
    """Fit a discretiser that needs samples (quantile bins) before learning starts."""
    disc = parts.discretiser
    if not (isinstance(disc, FittedDiscretiser) and disc.needs_fit):
        return
    samples = None
    if disc.demonstrations:
        samples = _demonstration_samples(disc.demonstrations, disc.fitted_bins)  # type: ignore[attr-defined]
    if samples is None:
        samples = _random_rollout_samples(parts, disc, disc.fit_episodes)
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


def _random_rollout_samples(
    parts: _Parts, disc: FittedDiscretiser, episodes: int
) -> dict[str, np.ndarray]:
    """Observations at the decision points of uniformly random macro rollouts."""
    seen: list[np.ndarray] = []

    def record(observation: np.ndarray) -> int:
        seen.append(np.asarray(observation, dtype=np.float64))
        return 0

    executor = MacroExecutor(
        parts.env, parts.macros, record, parts.reward, max_episode_ticks=parts.max_episode_ticks
    )
    rng = np.random.default_rng([parts.seed, 0xF17])
    k = parts.macros.n_macros
    for e in range(episodes):
        executor.run_episode(
            lambda _s: min(int(rng.random() * k), k - 1), seed=episode_seed(parts.seed, e, 0xF17)
        )
    observations = np.stack(seen)
    names = list(disc.feature_names)
    return {name: observations[:, names.index(name)] for name in disc.features}


def _build_learner(disc: Discretiser, config: Mapping[str, Any], n_macros: int) -> Learner:
    """The learner, over one table per grid when the discretiser has several tilings."""
    tilings, cells = tiling(disc)
    rows = disc.n_states if tilings == 1 else tilings * cells
    learner = registry.build("learner", config, n_states=rows, n_macros=n_macros)
    if tilings > 1:
        if not isinstance(learner, TabularLearner):
            raise ConfigError(
                f"learner {config.get('name')!r} cannot learn over "
                f"discretiser.tilings={tilings} (only TabularLearner subclasses can)"
            )
        learner.use_tilings(tilings, cells)
    return learner
