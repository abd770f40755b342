"""Macros for any Gymnasium RL library: :class:`MacroActions` turns a macro library into
``Discrete(K)``. The simulators' noise wrappers (:class:`ActionNoise`, :class:`ObservationNoise`,
:class:`StartNoise`, from :mod:`macrolab.simulators.noise`) are importable from here too.

Stable-Baselines3, CleanRL, RLlib and the rest learn over ``gymnasium.Env`` objects. Wrapped in
:class:`MacroActions`, any macrolab simulator (or any env with the same interface:
``movement_names``, a ``[steer, accel, brake]``-style Box action, ``info`` with
``progress_m``) offers the K macros of a :class:`~macrolab.generation.library.MacroLibrary` as
its actions. One ``step(k)`` runs macro ``k`` to its end, each primitive held for its ticks,
through the executor's own :meth:`~macrolab.execution.executor.MacroExecutor.run_macro` (the
code the tabular learners train with), so the two cannot drift apart.

The step's reward is the macro's reward through a macrolab Reward Collector (the simulator's
own per-tick reward is ignored, as the executor ignores it), ``sum_i gamma^i r_i`` over the
macro's ticks for the per-tick ``gamma`` given (1: the plain sum). ``info`` adds, to the
simulator's ``info`` after the macro's last tick:

- ``macro``: the macro run; ``ticks``: ticks it ran; ``duration_s``: the game time it took;
- ``episode_ticks`` / ``game_time_s``: ticks and game time since reset;
- ``discount``: ``gamma ** ticks``, the factor an SMDP learner puts on the next state's value
  (``Q(s, b) <- R + discount * max Q(s', .)``); with ``gamma=1`` use your own per-second
  discount on ``duration_s``;
- ``reward_sum``: the undiscounted sum of the macro's per-tick rewards.

It terminates and truncates as the executor does: ``terminated`` when the simulator ends the
episode (finished or off the track), ``truncated`` at the simulator's time limit or at
``max_episode_s`` (which cuts the running macro).
"""

from __future__ import annotations

import importlib.resources
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from macrolab import registry
from macrolab.errors import ConfigError, MacrolabError
from macrolab.execution.executor import MacroExecutor, pack_for_simulator
from macrolab.protocols import Reward
from macrolab.simulators.common import wrapper_attr
from macrolab.simulators.noise import ActionNoise, ObservationNoise, StartNoise
from macrolab.units import TICK_MS

#: The reward the main job (``macrolab``, ``conf/config.yaml``) chooses; a test checks the two
#: agree.
MAIN_JOB_REWARD = "progress"


def reward_config(name: str = MAIN_JOB_REWARD) -> dict[str, Any]:
    """The config the main job uses for reward ``name``: ``conf/reward/<name>.yaml`` with
    ``conf/tuned/reward/<name>.yaml`` over it (as ``config.yaml`` composes them)."""
    from omegaconf import OmegaConf

    conf = importlib.resources.files("macrolab.conf")
    base = conf.joinpath("reward", f"{name}.yaml")
    if not base.is_file():
        names = sorted(p.name.removesuffix(".yaml") for p in conf.joinpath("reward").iterdir())
        raise ConfigError(f"reward={name}: no config {name!r}; available: {', '.join(names)}")
    node = OmegaConf.create(registry.load_config_file(str(base)))
    tuned = conf.joinpath("tuned", "reward", f"{name}.yaml")
    if tuned.is_file():
        node = OmegaConf.merge(node, OmegaConf.load(str(tuned)))
    return dict(OmegaConf.to_container(node, resolve=True))  # type: ignore[arg-type]


def build_reward(reward: Any, env: gym.Env) -> Any:
    """A Reward Collector from an object, a config mapping (``name`` plus parameters) or a
    name (its main-job config, :func:`reward_config`)."""
    if isinstance(reward, Reward):
        return reward
    config = reward_config(reward) if isinstance(reward, str) else dict(reward)
    section = wrapper_attr(env, "section_length_m")
    return registry.build(
        "reward", config, section_length_m=None if section is None else float(section)
    )


class MacroActions(gym.Wrapper):
    """A macrolab simulator whose actions are the K macros of a library (see module doc).

    Args:
        env: the simulator (``registry.build("simulator", ...)``, ``gymnasium.make`` of a
            ``macrolab/...`` id, or any env exposing ``movement_names``).
        library: a :class:`~macrolab.generation.library.MacroLibrary`, or a path to one.
        reward: the Reward Collector: a name (``"progress"``, the main job's, with its tuned
            values), a config mapping, or an object with ``reset`` and ``__call__``.
        gamma: per-tick discount inside a macro (1: the step reward is the plain sum).
        max_episode_s: cut the episode after this much game time (None: only the
            simulator's own limit).
    """

    def __init__(
        self,
        env: gym.Env,
        library: Any,
        *,
        reward: Any = MAIN_JOB_REWARD,
        gamma: float = 1.0,
        max_episode_s: float | None = None,
    ) -> None:
        super().__init__(env)
        from macrolab.execution.training import load_library

        movement_names = tuple(wrapper_attr(env, "movement_names", ()))
        if not movement_names:
            raise ConfigError(
                f"MacroActions: the simulator {type(env.unwrapped).__name__} has no movement_names"
            )
        if not 0.0 < float(gamma) <= 1.0:
            raise ConfigError(f"MacroActions: gamma must be in (0, 1], got {gamma!r}")
        self.library = load_library(library)
        self.macros = pack_for_simulator(self.library, movement_names)
        self.reward = build_reward(reward, env)
        self.gamma = float(gamma)
        self.tick_s = float(wrapper_attr(env, "tick_ms", TICK_MS)) / 1000.0
        max_ticks = None
        if max_episode_s is not None:
            if not float(max_episode_s) > 0:
                raise ConfigError(f"MacroActions: max_episode_s must be > 0, got {max_episode_s!r}")
            max_ticks = max(1, int(round(float(max_episode_s) / self.tick_s)))
        self._executor = MacroExecutor(
            env, self.macros, lambda observation: 0, self.reward, gamma=self.gamma,
            max_episode_ticks=max_ticks,
        )  # fmt: skip
        self.action_space = spaces.Discrete(self.macros.n_macros)
        self.observation_space = env.observation_space
        self._ticks = 0
        self._ended = True

    @property
    def n_macros(self) -> int:
        """K, the number of actions."""
        return self.macros.n_macros

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self.reward.reset(observation, info)
        self._ticks = 0
        self._ended = False
        return observation, {**info, "episode_ticks": 0, "game_time_s": 0.0}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Run macro ``action`` to its end (or the episode's); see the module doc for ``info``."""
        if self._ended:
            raise gym.error.ResetNeeded("MacroActions: call reset() before step()")
        macro = int(np.asarray(action).reshape(()))
        if not 0 <= macro < self.macros.n_macros:
            raise ValueError(f"action {action!r} is not a macro index in [0, {self.n_macros})")
        step = self._executor.run_macro(macro, self._ticks)
        self._ticks += step.ticks
        self._ended = step.ended
        info: dict[str, Any] = {
            **step.info,
            "macro": macro,
            "ticks": step.ticks,
            "duration_s": step.ticks * self.tick_s,
            "episode_ticks": self._ticks,
            "game_time_s": self._ticks * self.tick_s,
            "discount": self.gamma**step.ticks,
            "reward_sum": step.ret,
        }
        return step.observation, float(step.reward), step.terminated, step.truncated, info


def macro_env(
    library: Any,
    simulator: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> MacroActions:
    """A :class:`MacroActions` over a simulator built from its config (default: the built-in
    ``track_driving`` with its config file's values); ``kwargs`` go to the wrapper."""
    from macrolab.execution.training import build_simulator

    env = build_simulator(dict(simulator or {"name": "track_driving"}))
    return MacroActions(env, library, **kwargs)


def record_video(
    simulator: Mapping[str, Any],
    library: Any,
    macros: Sequence[int],
    folder: str | os.PathLike[str],
    *,
    seed: int | None,
    max_episode_s: float | None = None,
    name_prefix: str = "evaluation",
) -> tuple[Path, dict[str, Any]]:
    """Film one episode: the simulator built from ``simulator`` with ``render_mode="rgb_array"``
    under gymnasium's ``RecordVideo`` (a frame per tick), driven by ``macros`` in turn.

    Replaying an evaluation's macro sequence with its reset ``seed`` films that evaluation
    (the simulators are deterministic given the seed; the returned ``info`` of the last tick
    shows it finished in the same time). Returns the MP4 and that ``info``. Needs moviepy
    (``pip install -e ".[video]"``).
    """
    from gymnasium.wrappers import RecordVideo

    from macrolab.execution.training import build_simulator

    try:
        import moviepy  # noqa: F401  (RecordVideo needs it; say so before any work)
    except ImportError:
        raise MacrolabError('video needs moviepy: pip install -e ".[video]"') from None
    folder = Path(folder)
    config = {**dict(simulator), "render_mode": "rgb_array"}
    base = build_simulator(config)
    fps = int(round(1000.0 / float(wrapper_attr(base, "tick_ms", TICK_MS))))
    base.metadata = {**base.metadata, "render_fps": fps}
    filmed = RecordVideo(
        base, str(folder), episode_trigger=lambda episode: True, name_prefix=name_prefix,
        disable_logger=True,
    )  # fmt: skip
    env = MacroActions(filmed, library, max_episode_s=max_episode_s)
    _, info = env.reset(seed=seed)
    for macro in macros:
        _, _, terminated, truncated, info = env.step(int(macro))
        if terminated or truncated:
            break
    filmed.close()
    videos = sorted(folder.glob(f"{name_prefix}*.mp4"))
    if not videos:
        raise MacrolabError(f"{folder}: RecordVideo wrote no video")
    return videos[-1], info


def film_evaluation(
    settings: Mapping[str, Any], library: Any, result: Any, folder: str | os.PathLike[str]
) -> Path:
    """Film a training run's final greedy evaluation (``tracking.video=true`` in the main job):
    :func:`record_video` replaying its macros from its reset seed, checked to end the same."""
    from macrolab.execution.training import TrainingSettings, episode_seed

    final = result.final
    training = TrainingSettings.from_config(settings.get("training"))
    video, info = record_video(
        settings["simulator"], library, final.macros, folder,
        seed=episode_seed(int(settings["seed"]), int(final.episode)),
        max_episode_s=training.max_episode_s,
    )  # fmt: skip
    filmed = info.get("section_time_s") if info.get("finished") else None
    wanted = final.section_time_s if final.completed else None
    if filmed != wanted:
        raise MacrolabError(
            f"the filmed episode ended otherwise ({filmed}) than the evaluation ({wanted})"
        )
    return video


__all__ = [
    "MAIN_JOB_REWARD",
    "ActionNoise",
    "MacroActions",
    "ObservationNoise",
    "StartNoise",
    "build_reward",
    "film_evaluation",
    "macro_env",
    "record_video",
    "reward_config",
]
