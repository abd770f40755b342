"""Noise as gymnasium wrappers: action, observation and start-state noise around any simulator.

A simulator computes its physics noise-free; these wrappers add Gaussian noise around it, drawn
from the simulator's own seeded generator (``env.np_random``), so an episode is still fixed by
its reset seed. The simulator configs select them with three keys, each naming the standard
deviations by name (an empty mapping: no wrapper):

* ``action_noise_std`` (:class:`ActionNoise`): by movement name, added to the action every tick,
  then clipped to the action space;
* ``observation_noise_std`` (:class:`ObservationNoise`): by feature name, added to every
  observation, then clipped to the observation space;
* ``start_noise_std`` (:class:`StartNoise`): ``lateral_m``, ``speed_mps``, ``heading_rad``, added
  to the start of every episode (passed to the simulator's ``reset`` as
  ``options["start_offsets"]``, a draw the simulator makes right after seeding).

They are stacked ``ObservationNoise(ActionNoise(StartNoise(env)))``, which draws in the order the
simulators drew when the noise was theirs: at reset the start, then the observation; at each
step the action, then the observation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from macrolab.errors import ConfigError
from macrolab.simulators.common import START_NOISE_NAMES, checked_movement, noise_vector

#: The config keys that select the noise wrappers, outermost last.
NOISE_KEYS: tuple[str, ...] = ("start_noise_std", "action_noise_std", "observation_noise_std")

#: The ``reset`` option a simulator reads its start offsets from (see :func:`start_offsets`).
START_OFFSETS_OPTION = "start_offsets"


class ActionNoise(gym.ActionWrapper):
    """Gaussian noise on the action every tick (by movement), clipped to the action space."""

    def __init__(self, env: gym.Env, std: np.ndarray) -> None:
        super().__init__(env)
        self.std = np.asarray(std, dtype=np.float64)

    def action(self, action: Any) -> np.ndarray:
        """The noisy action (a wrong action is refused with one line before any draw)."""
        movement = checked_movement(action) + self.np_random.normal(0.0, self.std)
        space = self.action_space
        return np.clip(movement, space.low, space.high)  # type: ignore[attr-defined]


class ObservationNoise(gym.ObservationWrapper):
    """Gaussian noise on the observation (by feature), clipped to the observation space."""

    def __init__(self, env: gym.Env, std: np.ndarray) -> None:
        super().__init__(env)
        self.std = np.asarray(std, dtype=np.float64)

    def observation(self, observation: Any) -> np.ndarray:
        """The noisy float32 observation."""
        noisy = np.asarray(observation, dtype=np.float64) + self.np_random.normal(0.0, self.std)
        space = self.observation_space
        return np.clip(noisy, space.low, space.high).astype(np.float32)  # type: ignore[attr-defined]


class StartNoise(gym.Wrapper):
    """Gaussian noise on the start (``lateral_m``, ``speed_mps``, ``heading_rad``) of each episode.

    The draw is handed to the simulator as ``options["start_offsets"]``: a function the
    simulator calls with its generator right after seeding, so the draw comes from the episode's
    seed. Offsets the caller gives there are kept, and the noise is added to them.
    """

    def __init__(self, env: gym.Env, std: np.ndarray) -> None:
        super().__init__(env)
        self.std = np.asarray(std, dtype=np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the simulator with this episode's start noise."""
        options = dict(options or {})
        given = options.get(START_OFFSETS_OPTION)

        def draw(rng: np.random.Generator) -> tuple[float, float, float]:
            base = np.asarray(start_offsets({START_OFFSETS_OPTION: given}, rng), np.float64)
            lateral, speed, heading = base + rng.normal(0.0, self.std)
            return float(lateral), float(speed), float(heading)

        options[START_OFFSETS_OPTION] = draw
        return self.env.reset(seed=seed, options=options)


def start_offsets(
    options: Mapping[str, Any] | None, rng: np.random.Generator
) -> tuple[float, float, float]:
    """``(lateral, speed, heading)`` offsets of an episode's start from ``reset``'s options.

    ``options["start_offsets"]`` may be absent (no offset), a mapping by
    :data:`~macrolab.simulators.common.START_NOISE_NAMES`, or a function of the simulator's
    generator returning the three offsets (what :class:`StartNoise` passes).
    """
    value = (options or {}).get(START_OFFSETS_OPTION)
    if value is None:
        return 0.0, 0.0, 0.0
    if callable(value):
        lateral, speed, heading = value(rng)
        return float(lateral), float(speed), float(heading)
    if not isinstance(value, Mapping) or any(key not in START_NOISE_NAMES for key in value):
        raise ConfigError(
            f"reset options {START_OFFSETS_OPTION!r} must map "
            f"{', '.join(START_NOISE_NAMES)} to numbers, got {value!r}"
        )
    lateral, speed, heading = (float(value.get(key, 0.0)) for key in START_NOISE_NAMES)
    return lateral, speed, heading


def noise_stds(
    config: Mapping[str, Any],
    *,
    movement_names: Sequence[str],
    feature_names: Sequence[str],
    fixed_start: str | None = None,
) -> dict[str, np.ndarray]:
    """The noise vectors a simulator config asks for, by key of :data:`NOISE_KEYS` (checked,
    one line per mistake; all-zero or empty mappings are left out).

    ``fixed_start`` is why the simulator cannot move its start (``None``: it can); start noise
    is then refused with that reason.
    """
    names = {
        "start_noise_std": START_NOISE_NAMES,
        "action_noise_std": tuple(movement_names),
        "observation_noise_std": tuple(feature_names),
    }
    vectors: dict[str, np.ndarray] = {}
    for key in NOISE_KEYS:
        vector = noise_vector(f"simulator.{key}", config.get(key), names[key])
        if vector is None:
            continue
        if key == "start_noise_std" and fixed_start:
            raise ConfigError(f"simulator.{key}: {fixed_start}; give {{}} (no start noise)")
        vectors[key] = vector
    return vectors


WRAPPERS: dict[str, Callable[[gym.Env, np.ndarray], gym.Wrapper]] = {
    "start_noise_std": StartNoise,
    "action_noise_std": ActionNoise,
    "observation_noise_std": ObservationNoise,
}


def wrap_noise(env: gym.Env, stds: Mapping[str, np.ndarray]) -> gym.Env:
    """``env`` inside the noise wrappers of ``stds`` (from :func:`noise_stds`), in the order of
    :data:`NOISE_KEYS`: start innermost, observation outermost."""
    for key in NOISE_KEYS:
        if key in stds:
            env = WRAPPERS[key](env, stds[key])
    return env


def noise_wrappers(env: gym.Env) -> list[str]:
    """The config keys of the noise wrappers around ``env``, in the order of
    :data:`NOISE_KEYS`: the compiled path, which is noise-free, runs only when this is empty."""
    found = set()
    while isinstance(env, gym.Wrapper):
        found.update(key for key, wrapper in WRAPPERS.items() if isinstance(env, wrapper))
        env = env.env
    return [key for key in NOISE_KEYS if key in found]
