"""Deep-RL baselines with Stable-Baselines3 on the main job's task (``pip install -e ".[sb3]"``).

    python -m macrolab.baselines --actions macros --library pbd --steps 30000     # SB3 over macros
    python -m macrolab.baselines --actions macros --library human --steps 30000
    python -m macrolab.baselines --actions primitives --steps 150000              # flat baseline

The task is the main job's (``conf/config.yaml`` composed in-process, with any ``--set``
overrides): the simulator and its section (E-Track 5, 0..390 m from a standing start), the
reward with its tuned values, the episode limit ``training.max_episode_s``. Two action spaces:

- ``macros``: :class:`~macrolab.wrappers.MacroActions` over a library, ``Discrete(K)``:
  ``pbd`` (the main job's PbD library: the same cached demonstration and selection),
  ``human`` (Table 1) or a library file;
- ``primitives``: the flat baseline, a small discrete set of primitive movements
  (:data:`PRIMITIVE_STEER` x :data:`PRIMITIVE_PEDALS`) each held for ``--hold-ms`` (100 ms,
  the shortest hold of the scripted demonstrator; our choice, the paper has no flat arm). It
  is ``MacroActions`` over one-primitive macros, so both arms run through the same executor.

The agent (PPO or DQN, SB3's defaults but for ``gamma``) learns for ``--steps`` decisions on
normalised observations (SB3's ``VecNormalize``). ``gamma`` per decision is the main job's
per-tick discount raised to the mean ticks of an action, so every arm looks about as far ahead
in game time (our choice; SB3 has no SMDP discount). The result, one deterministic episode of
the learnt policy from the same start, and the training cost in simulator ticks, is printed
and written as JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.errors import ConfigError, MacrolabError

#: The flat baseline's wheel positions (normalised; the scripted driver's wheel stays within
#: about +-0.2 on E-Track 5's section, so +-0.3 leaves room) and pedal settings
#: ``(accel, brake)``. Our choice: the paper has no flat arm.
PRIMITIVE_STEER: tuple[float, ...] = (-0.3, -0.1, 0.0, 0.1, 0.3)
PRIMITIVE_PEDALS: tuple[tuple[float, float], ...] = ((1.0, 0.0), (0.5, 0.0), (0.0, 0.0), (0.0, 1.0))
ALGORITHMS = ("ppo", "dqn")


def main_job_settings(overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The main job's config (``conf/config.yaml`` with ``overrides``), resolved, as a job sees
    it; the working directory is the root for ``outputs/`` as for ``macrolab``."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.errors import HydraException
    from omegaconf import OmegaConf

    from macrolab.config import to_container

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            cfg = compose("config", list(overrides), return_hydra_config=True)
        cfg.hydra.runtime.output_dir = str(Path.cwd())
        HydraConfig.instance().set_config(cfg)
        job = OmegaConf.masked_copy(cfg, [key for key in cfg if key != "hydra"])
        return to_container(job)
    except HydraException as error:
        raise ConfigError(f"--set: {' '.join(str(error).split())}") from None
    finally:
        GlobalHydra.instance().clear()


def primitive_library(hold_ms: int) -> Any:
    """The flat baseline's actions as one-primitive macros held for ``hold_ms``."""
    from macrolab.generation.library import Macro, MacroLibrary
    from macrolab.units import DRIVING_MOVEMENTS

    macros = [
        Macro(
            np.array([[steer, accel, brake]], np.float32),
            np.array([hold_ms], np.int32),
            name=f"steer{steer:+.1f}/accel{accel:g}/brake{brake:g}",
        )
        for steer in PRIMITIVE_STEER
        for accel, brake in PRIMITIVE_PEDALS
    ]
    return MacroLibrary(DRIVING_MOVEMENTS, macros, {"arm": f"primitives-{hold_ms}ms"})


def resolve_library(name: str, settings: dict[str, Any]) -> Any:
    """``pbd`` (the main job's PbD library), ``human`` (Table 1) or a library file."""
    from macrolab.experiment import pipeline
    from macrolab.generation.library import MacroLibrary

    if name == "pbd":
        cache = Path(settings["paths"]["cache_dir"]).resolve()
        collected = pipeline.demonstrations(settings, cache, progress=False)
        return pipeline.macro_library(settings, collected)[0]
    if name == "human":
        from macrolab.apps.train import resolve_library_path

        return MacroLibrary.load(
            resolve_library_path("pkg://macrolab.conf/macro_libraries/human_table1.yaml")
        )
    return MacroLibrary.load(Path(name).expanduser())


def make_env(settings: dict[str, Any], library: Any) -> Any:
    """The task's simulator with ``library`` as its actions (:class:`MacroActions`)."""
    from macrolab.execution.training import build_simulator
    from macrolab.wrappers import MacroActions

    return MacroActions(
        build_simulator(settings["simulator"]),
        library,
        reward=settings["reward"],
        max_episode_s=float(settings["training"]["max_episode_s"]),
    )


def decision_gamma(settings: dict[str, Any], library: Any) -> float:
    """The per-tick discount of the main job's learner raised to the mean ticks of an action."""
    from macrolab.units import ms_to_ticks

    per_tick = float(settings["learner"].get("gamma", 1.0))
    ticks = float(np.mean([ms_to_ticks(m.total_ms) for m in library.macros]))
    return per_tick**ticks


def _import_sb3() -> tuple[Any, Any, Any, Any, Any]:
    """SB3's ``(DQN, PPO, BaseCallback, DummyVecEnv, VecNormalize)``, or a one-line error
    saying how to install it."""
    try:
        from stable_baselines3 import DQN, PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError:
        raise MacrolabError(
            "Stable-Baselines3 is not installed: pip install torch==2.13.0 (a CPU build) "
            'then pip install -e ".[sb3]"'
        ) from None
    return DQN, PPO, BaseCallback, DummyVecEnv, VecNormalize


def _arm(
    actions: str, library_name: str, algorithm: str, hold_ms: int, settings: dict[str, Any]
) -> tuple[Any, str]:
    """The arm's action library and its one-line name."""
    if actions == "macros":
        library = resolve_library(library_name, settings)
        return library, f"{algorithm} over {library_name} macros"
    library = primitive_library(hold_ms)
    return library, f"{algorithm} over {len(library)} primitives held {hold_ms} ms"


def _counting_callback(base: Any, counts: dict[str, int]) -> Any:
    """An SB3 callback (subclass of ``base``) adding simulator ticks, episodes and finishes
    while learning into ``counts``."""

    class Count(base):  # type: ignore[misc, valid-type]
        """Simulator ticks, episodes and finishes while learning."""

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                counts["ticks"] += int(info["ticks"])
                if done:
                    counts["episodes"] += 1
                    counts["finished"] += int(bool(info.get("finished", False)))
            return True

    return Count()


def _model(
    sb3: tuple[Any, ...],
    venv: Any,
    algorithm: str,
    *,
    gamma: float,
    seed: int,
    steps: int,
    n_steps: int,
) -> Any:
    """The untrained PPO or DQN agent: SB3's defaults but for ``gamma`` (and PPO's rollout)."""
    dqn, ppo = sb3[0], sb3[1]
    if algorithm == "ppo":
        batch = min(64, n_steps)
        return ppo("MlpPolicy", venv, gamma=gamma, seed=seed, verbose=0, device="cpu",
                   n_steps=n_steps, batch_size=batch)  # fmt: skip
    return dqn("MlpPolicy", venv, gamma=gamma, seed=seed, verbose=0, device="cpu",
               learning_starts=min(100, steps))  # fmt: skip


def _greedy_episode(
    settings: dict[str, Any], library: Any, venv: Any, model: Any, seed: int
) -> dict[str, Any]:
    """One deterministic episode of the learnt policy from the same start; its last info."""
    venv.training = False
    env = make_env(settings, library)
    observation, info = env.reset(seed=seed)
    while True:
        normalised = venv.normalize_obs(np.asarray(observation)[None])
        action, _ = model.predict(normalised, deterministic=True)
        observation, _, terminated, truncated, info = env.step(int(action[0]))
        if terminated or truncated:
            return info


def _summary(result: dict[str, Any]) -> str:
    """The one line :func:`run` prints about its result."""
    time_text = (
        f"{result['eval_section_time_s']:.3f} s"
        if result["eval_finished"]
        else f"did not finish ({result['eval_status']} at {result['eval_progress_m']:.0f} m)"
    )
    return (
        f"{result['arm']}: {result['decisions_trained']:,} decisions, "
        f"{result['training_ticks']:,} simulator ticks, {result['training_episodes']:,} episodes "
        f"({result['training_finished']:,} finished), {result['wall_s']:.0f} s; "
        f"greedy episode {time_text}"
    )


def run(
    *,
    actions: str,
    library_name: str,
    algorithm: str,
    steps: int,
    seed: int,
    hold_ms: int,
    n_steps: int = 2048,
    gamma: float | None = None,
    overrides: Sequence[str] = (),
    echo: Any = print,
) -> dict[str, Any]:
    """Train one SB3 agent on the task and evaluate it (see the module doc); returns the result."""
    sb3 = _import_sb3()
    dummy_vec_env, vec_normalize = sb3[3], sb3[4]
    import torch

    torch.set_num_threads(1)
    settings = main_job_settings(overrides)
    library, arm = _arm(actions, library_name, algorithm, hold_ms, settings)
    gamma = decision_gamma(settings, library) if gamma is None else float(gamma)
    counts = {"ticks": 0, "episodes": 0, "finished": 0}
    venv = vec_normalize(
        dummy_vec_env([lambda: make_env(settings, library)]), norm_obs=True, norm_reward=False
    )
    venv.seed(seed)
    model = _model(sb3, venv, algorithm, gamma=gamma, seed=seed, steps=steps, n_steps=n_steps)
    began = time.perf_counter()
    model.learn(total_timesteps=steps, callback=_counting_callback(sb3[2], counts))
    wall = time.perf_counter() - began

    info = _greedy_episode(settings, library, venv, model, seed)
    finished = bool(info.get("finished", False))
    result = {
        "arm": arm,
        "actions": actions,
        "library": library_name if actions == "macros" else f"primitives-{hold_ms}ms",
        "algorithm": algorithm,
        "seed": seed,
        "decisions_trained": int(model.num_timesteps),
        "gamma_per_decision": gamma,
        "training_ticks": counts["ticks"],
        "training_episodes": counts["episodes"],
        "training_finished": counts["finished"],
        "wall_s": wall,
        "eval_finished": finished,
        "eval_section_time_s": float(info["section_time_s"]) if finished else None,
        "eval_progress_m": float(info.get("progress_m", math.nan)),
        "eval_status": str(info.get("status", "")),
    }
    echo(_summary(result))
    return result


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m macrolab.baselines``: see the module doc."""
    from macrolab.errors import exit_on_user_error
    from macrolab.files import atomic_write_text

    parser = argparse.ArgumentParser(
        prog="python -m macrolab.baselines", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--actions", choices=("macros", "primitives"), default="macros")
    parser.add_argument("--library", default="pbd", help="pbd | human | a library file")
    parser.add_argument("--algo", choices=ALGORITHMS, default="ppo")
    parser.add_argument("--steps", type=int, default=30_000, help="decisions to learn for")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hold-ms", type=int, default=100, help="primitives: hold per action")
    parser.add_argument("--n-steps", type=int, default=2048, help="PPO: decisions per rollout")
    parser.add_argument("--gamma", type=float, default=None,
                        help="discount per decision (default: 0.99 per tick ** mean ticks)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a Hydra override of the main job's config (repeatable)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=None, help="the result's JSON file")
    args = parser.parse_args(argv)
    if args.gamma is not None and not 0.0 < args.gamma <= 1.0:
        parser.error("--gamma must be in (0, 1]")
    if args.steps < 1 or args.hold_ms < 20 or args.seed < 0 or args.n_steps < 2:
        parser.error(
            "--steps must be >= 1, --hold-ms >= 20 (one tick), --seed >= 0, --n-steps >= 2"
        )

    def go() -> None:
        result = run(actions=args.actions, library_name=args.library, algorithm=args.algo,
                     steps=args.steps, seed=args.seed, hold_ms=args.hold_ms,
                     n_steps=args.n_steps, gamma=args.gamma, overrides=args.set)  # fmt: skip
        gamma = "" if args.gamma is None else f"-gamma{args.gamma:g}"
        out = args.out or Path("outputs/baselines") / (
            f"{result['library']}-{args.algo}-{args.steps}{gamma}-seed{args.seed}.json"
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out, json.dumps(result, indent=2) + "\n")
        print(f"wrote {out}")

    exit_on_user_error(go)()


if __name__ == "__main__":
    main(sys.argv[1:])
