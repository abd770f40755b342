"""One job of the paper's experiment: demonstrate -> generate -> train -> evaluate -> track.

:func:`run_job` takes the composed config of the main app (``conf/config.yaml``) and

1. records the demonstrations (the scripted driver, 10 races x 2 laps by default) and segments
   them into primitives, once per demonstration config: the result is cached under
   ``paths.cache_dir`` (keyed by the config's hash, built under a file lock), so the jobs of a
   multirun share one demonstration, as the paper's two arms share one person's driving;
2. measures the demonstrator's own time on the section (``demo/section_time_s``);
3. builds the arm's macro library: ``macros=pbd`` generates it from the primitives (candidates
   up to ``eps_duration_ms``, ``k`` macros by ``selector`` over ``distance``), ``macros=
   human_table1`` or ``macros=file`` loads a library file;
4. trains the agent on the section (``learner``, ``discretiser``, ``reward``, ``training``);
5. evaluates the greedy policy: section time, completion, lateral deviation from the
   demonstrator's path, steering reversals per second;
6. logs everything to one MLflow run (tags, flattened config, per-episode metrics, artifacts and
   the paper's Fig. 4, 5 and 6 for this run).

Each step is a stage function of typed inputs and outputs (:func:`job_settings` -> :class:`Job`,
its checks :func:`checked_settings`; :func:`demonstrate` -> :class:`Demonstration`,
:func:`make_macros` -> :class:`Macros`,
:func:`train_job` -> :class:`Trained`, :func:`evaluate_job` -> :class:`Evaluated`,
:func:`track_start` and :func:`track`), and :func:`run_job` is those few lines.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
from omegaconf import DictConfig, OmegaConf

from macrolab import registry
from macrolab.config import (
    EvaluationSchema,
    MainSchema,
    TrainSchema,
    is_number,
    positive_int,
    positive_number,
    require_keys,
    require_seed,
    schema_keys,
    to_container,
)
from macrolab.cputime import cpu_seconds
from macrolab.errors import ConfigError
from macrolab.experiment import tracking as tr
from macrolab.files import (
    atomic_save_figure,
    atomic_write_text,
    columns_csv,
    file_lock,
    fingerprint,
    locked_elsewhere,
    resolve_package_path,
)
from macrolab.protocols import CONTEXT_PARAMETERS, TrackSimulator

log = logging.getLogger(__name__)

MACROS_KEYS = (
    "arm",
    "source",
    "path",
    "k",
    "eps_duration_ms",
    "movement_scale",
    "candidate_races",
    "device_wheel_lock",
)
#: Parameters the stages pass to components themselves (not set in config).


@dataclass
class JobResult:
    """What one job measured (also logged to MLflow)."""

    arm: str
    seed: int
    metrics: dict[str, float]
    run_id: str | None
    out_dir: Path
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def objective(self) -> float:
        """The job's one number for a sweeper: ``eval/objective_s`` (see :func:`objective_s`)."""
        return float(self.metrics[OBJECTIVE])


#: The main app's return value, a scalar for sweepers (Optuna, Ax, Nevergrad): minimise it.
OBJECTIVE = "eval/objective_s"


def objective_s(
    section_time_s: float | None, progress_m: float, section_length_m: float, limit_s: float
) -> float:
    """The greedy run's section time, or for a run that did not finish a penalty above any
    finish: the episode's time limit plus the share of the section left times that limit.

    A finish takes less than the limit (``training.max_episode_s``, 60 s), so every finished run
    scores below every unfinished one, and of two unfinished runs the one that drove further
    scores lower (a 390 m section left at 300 m: 60 + 60 x 90/390 = 73.8).
    """
    if section_time_s is not None and math.isfinite(section_time_s):
        return float(section_time_s)
    left = min(max(1.0 - float(progress_m) / float(section_length_m), 0.0), 1.0)
    return float(limit_s) * (1.0 + left)


# -- the stages ------------------------------------------------------------------------------
def demonstration_key(settings: Mapping[str, Any]) -> str:
    """The cache key of a config's demonstration: what the demonstrator actually drives.

    A demonstrator that drives whole laps (``laps: N``) ignores the simulator's section, so
    configs that differ only in the section share one demonstration; ``laps: null`` drives the
    simulator's own episode, so there the section is part of the key.
    """
    from macrolab.demonstrations.collect import simulator_for_laps

    demonstrator = settings["demonstrator"]
    laps = demonstrator.get("laps")
    return fingerprint(
        simulator_for_laps(settings["simulator"], None if laps is None else int(laps)),
        demonstrator,
        settings["segmentation"],
        settings["demo_seed"],
    )


#: written beside a cached demonstration once it is complete: the demonstration is then read,
#: never driven or rewritten again (other jobs read it without waiting for the lock)
DEMONSTRATION_DONE = "complete.json"


def demonstrations(settings: Mapping[str, Any], cache_dir: Path, *, progress: bool = True) -> Any:
    """The demonstration of this config, recorded once and cached (see the module doc).

    A demonstration read from a user's file (a demonstrator with a ``path``) is collected
    again each time, as that file may have changed; any other is read from the cache once
    complete.
    """
    from macrolab.demonstrations.collect import collect_demonstrations

    demonstrator = settings["demonstrator"]
    key = demonstration_key(settings)
    folder = cache_dir / "demonstrations" / key
    cacheable = "path" not in demonstrator
    if cacheable and (folder / DEMONSTRATION_DONE).is_file():
        return _cached_demonstration(folder, settings["segmentation"])
    with file_lock(cache_dir / "demonstrations" / f"{key}.lock"):
        if cacheable and (folder / DEMONSTRATION_DONE).is_file():
            return _cached_demonstration(folder, settings["segmentation"])
        collected = collect_demonstrations(
            settings["simulator"],
            demonstrator,
            settings["segmentation"],
            seed=int(settings["demo_seed"]),
            out_dir=folder,
            progress=progress,
        )
        if cacheable and collected.demo is not None:
            atomic_write_text(folder / DEMONSTRATION_DONE, json.dumps({"key": key}) + "\n")
        return collected


def _cached_demonstration(folder: Path, segmentation: Mapping[str, Any] | None) -> Any:
    """A complete cached demonstration, read: what collecting it again returns, to the bit
    (``collect_demonstrations`` segments the demo file it has written and read back)."""
    from macrolab.demonstrations.collect import DEMO_FILE, PRIMITIVE_FILE, Collected
    from macrolab.demonstrations.demofile import load_demo
    from macrolab.demonstrations.segmentation import SegmentationOptions, segment_races

    demo = load_demo(folder / DEMO_FILE)
    options = SegmentationOptions.from_config(dict(segmentation or {}))
    primitives = segment_races(demo.races, options)
    return Collected(demo, primitives, folder / DEMO_FILE, folder / PRIMITIVE_FILE, len(demo.races))


def library_beam_search(
    env: Any,
    library: Any,
    settings: Mapping[str, Any],
    beam: Mapping[str, Any],
    cache_dir: Path,
    *,
    wait: bool = True,
) -> dict[str, Any] | None:
    """What ``library`` allows on the section (two searches), cached per library and section.

    The jobs of a sweep that share a library (every seed of one demonstration: Maximin is
    deterministic) search it once. None when the simulator does not support the search;
    :data:`SEARCH_BUSY` when ``wait`` is false and another job is searching it now (the caller
    trains meanwhile and asks again, rather than waiting idle).
    """
    from macrolab.execution.library_search import library_allows

    width, paces, cell = beam_settings(beam)
    limit = float(settings.get("training", {}).get("max_episode_s", 60.0))
    key = fingerprint(
        settings["simulator"], list(library.movement_names), library_content(library), width, paces,
        cell, limit,
    )  # fmt: skip
    path = cache_dir / "beam_search" / f"{key}.json"
    lock = cache_dir / "beam_search" / f"{key}.lock"
    if not wait and not path.is_file() and locked_elsewhere(lock):
        return SEARCH_BUSY
    with file_lock(lock):
        if path.is_file():
            return json.loads(path.read_text())
        found = library_allows(
            env, library, width=width, ghost_mps=paces, cell=cell, max_time_s=limit
        )
        if found is None:
            return None
        result = {"section_time_s": found.section_time_s, "macros": found.macros,
                  "found_by": found.method, "width": width, "ghost_mps": paces,
                  "cell": cell}  # fmt: skip
        atomic_write_text(path, json.dumps(result))
        return result


#: :func:`library_beam_search`'s answer when another job holds the search (``wait=False``)
SEARCH_BUSY: dict[str, Any] = {"busy": True}


def library_content(library: Any) -> str:
    """A hash of what a library's macros are (movements, durations, names), not its metadata:
    every seed of a deterministic selector (Maximin) gives the same one."""
    movements, ticks, offsets = library.packed()
    return fingerprint(
        list(library.movement_names), np.asarray(movements), np.asarray(ticks), np.asarray(offsets)
    )


def macro_figure(
    library: Any, path: Path, cache_dir: Path, *, title: str, max_macros: int = 16
) -> None:
    """Fig. 4 of ``library`` at ``path``: drawn once per library content and title (seconds),
    then copied from ``cache_dir/figures/`` for every job with the same macros."""
    import shutil

    from macrolab.generation.figures import plot_macros

    key = fingerprint(library_content(library), title, max_macros)
    cached = cache_dir / "figures" / f"fig4_{key}.png"
    if not cached.is_file():
        with file_lock(cache_dir / "figures" / f"fig4_{key}.lock"):
            if not cached.is_file():
                plot_macros(library, cached, max_macros=max_macros, title=title)
    partial = path.with_name(f".{path.name}.partial")
    shutil.copyfile(cached, partial)
    partial.replace(path)


BEAM_SEARCH_KEYS = ("enabled", "width", "ghost_mps", "cell")


def beam_settings(beam: Mapping[str, Any]) -> tuple[int, list[float], list[float] | None]:
    """(width, ghost paces, cell) of ``evaluation.beam_search``, or a one-line ConfigError."""
    require_keys(beam, BEAM_SEARCH_KEYS, where="evaluation.beam_search")
    width = positive_int({"width": beam.get("width", 40)}, "width", where="evaluation.beam_search")
    paces = beam.get("ghost_mps", (20.0, 25.0, 30.0))
    paces = [paces] if isinstance(paces, int | float) else paces
    if (
        isinstance(paces, str | Mapping)
        or not paces
        or not all(is_number(p) and p > 0 for p in paces)
    ):
        raise ConfigError(
            "evaluation.beam_search.ghost_mps must be a positive speed in m/s or a list of "
            f"them, got {beam.get('ghost_mps')!r}"
        )
    cell = beam.get("cell", (8.0, 4.0, 4.0))
    if cell is not None and (
        isinstance(cell, str | Mapping)
        or not hasattr(cell, "__len__")
        or len(cell) != 3
        or not all(is_number(c) and c > 0 for c in cell)
    ):
        raise ConfigError(
            "evaluation.beam_search.cell must be null or three positive sizes [progress m, "
            f"speed m/s, lateral m], got {cell!r}"
        )
    return width, [float(p) for p in paces], None if cell is None else [float(c) for c in cell]


@dataclass(frozen=True)
class SectionReference:
    """The demonstrator on the training section: its times and its path."""

    times_s: np.ndarray
    flying_times_s: np.ndarray
    standing_start: bool
    progress_m: np.ndarray  # grid along the section (1 m)
    lateral_m: np.ndarray  # the demonstrator's mean lateral offset on the grid
    paths: list[dict[str, np.ndarray]]  # x, y, progress_m, lateral_m, steer per passage
    zigzag_per_s: float


def section_reference(collected: Any, env: Any, *, zigzag_deadband: float) -> SectionReference:
    """Cut the demonstrator's passages through the training section out of its races.

    If the episode starts from rest at the start line (TORCS's race start), only each race's
    first passage is comparable (a standing start); otherwise every passage is used.
    """
    from macrolab.execution.setup import simulator_attr

    base = env.unwrapped
    start_m = float(simulator_attr(env, "start_m", 0.0))
    length = float(base.section_length_m)
    track_length = float(base.track.length_m)
    standing = start_m == 0.0 and float(simulator_attr(env, "start_speed_mps", 0.0)) == 0.0
    passages: list[dict[str, np.ndarray]] = []
    times, flying = [], []
    races = collected.demo.races if collected.demo is not None else []  # primitives only
    for race in races:
        distance = race.distance_m
        t = race.state_times_s()[1:]
        lap = 0
        while True:
            entry = lap * track_length + start_m
            lap += 1
            if entry + length > distance[-1]:
                break
            if entry < distance[0] - 1e-6 and not (lap == 1 and standing):
                continue
            inside = (distance >= entry) & (distance <= entry + length)
            if inside.sum() < 2:
                continue
            t_in = float(np.interp(entry, distance, t)) if entry >= distance[0] else 0.0
            t_out = float(np.interp(entry + length, distance, t))
            is_first = lap == 1
            (times if (is_first or not standing) else flying).append(t_out - t_in)
            if is_first or not standing:
                passages.append(
                    {
                        "x": race.x[inside],
                        "y": race.y[inside],
                        "progress_m": distance[inside] - entry,
                        "lateral_m": race.lateral_m[inside],
                        "steer": race.movements[inside, list(race.movement_names).index("steer")],
                        "time_s": t[inside] - t_in,
                    }
                )
    grid = np.arange(0.0, length + 1e-9, 1.0)
    lateral = (
        np.mean([np.interp(grid, p["progress_m"], p["lateral_m"]) for p in passages], axis=0)
        if passages
        else np.full(len(grid), np.nan)
    )
    zig = [zigzag_per_s(p["steer"], p["time_s"], zigzag_deadband) for p in passages]
    return SectionReference(
        times_s=np.asarray(times),
        flying_times_s=np.asarray(flying),
        standing_start=standing,
        progress_m=grid,
        lateral_m=lateral,
        paths=passages,
        zigzag_per_s=float(np.mean(zig)) if zig else math.nan,
    )


def zigzag_per_s(steer: np.ndarray, time_s: np.ndarray, deadband: float) -> float:
    """Steering reversals per second: sign changes of the wheel outside ``+-deadband``."""
    steer = np.asarray(steer, dtype=np.float64)
    if len(steer) < 2:
        return math.nan
    signs = np.sign(steer[np.abs(steer) > deadband])
    reversals = int(np.count_nonzero(np.diff(signs) != 0)) if len(signs) > 1 else 0
    duration = float(time_s[-1] - time_s[0]) if len(time_s) > 1 else 0.0
    return reversals / duration if duration > 0 else math.nan


def lateral_deviation_m(path: Mapping[str, np.ndarray], reference: SectionReference) -> float:
    """Mean |lateral offset - demonstrator's mean lateral offset| at equal progress (m).

    Over the stretch of the section the agent drove (its progress), 1 m steps.
    """
    progress = np.asarray(path.get("progress_m", []), dtype=np.float64)
    lateral = np.asarray(path.get("lateral_m", []), dtype=np.float64)
    if len(progress) < 2 or not np.isfinite(reference.lateral_m).any():
        return math.nan
    reach = float(np.nanmax(progress))
    grid = reference.progress_m[
        (reference.progress_m >= max(0.0, progress[0])) & (reference.progress_m <= reach)
    ]
    if len(grid) == 0:
        return math.nan
    order = np.argsort(progress, kind="stable")
    agent = np.interp(grid, progress[order], lateral[order])
    demo = np.interp(grid, reference.progress_m, reference.lateral_m)
    return float(np.mean(np.abs(agent - demo)))


def macro_library(
    settings: Mapping[str, Any], collected: Any, cache_dir: Path | None = None
) -> tuple[Any, dict[str, float]]:
    """The arm's macro library: generated from the demonstrations or loaded from a file. With
    ``cache_dir``, a selection is made once per distinct input and shared by every job that has
    it (every seed of a Maximin arm: :func:`macrolab.generation.stage.cached_library`)."""
    from macrolab.generation.library import MacroLibrary

    macros = settings["macros"]
    require_keys(macros, MACROS_KEYS, where="macros")
    source = macros.get("source")
    if source == "generate":
        from macrolab.generation.stage import cached_library, generate_library

        k = positive_int(macros, "k", where="macros")
        primitives = first_races(collected.primitives, macros.get("candidate_races"))
        generate = (
            generate_library
            if cache_dir is None
            else functools.partial(cached_library, cache_dir=cache_dir)
        )
        result = generate(
            primitives,
            k=k,
            eps_duration_ms=float(macros["eps_duration_ms"]),
            distance=settings["distance"],
            selector=settings["selector"],
            seed=int(settings["seed"]),
            source=str(collected.primitives_path),
            movement_scale=macros.get("movement_scale", "none"),
        )
        library = result.library
        library.metadata["arm"] = macros["arm"]
        return library, {"macros/candidates": float(len(result.candidates))}
    if source == "file":
        path = macros.get("path")
        if not path or path == "???":
            raise ConfigError("macros.path: give the library file (macros=file macros.path=...)")
        library = MacroLibrary.load(resolve_package_path(str(path)))
        return read_wheel(
            library, resolve_package_path(str(path)), macros.get("device_wheel_lock")
        ), {}
    raise ConfigError(f"macros.source must be 'generate' or 'file', got {source!r}")


def first_races(primitives: Any, races: Any) -> Any:
    """The primitives of the first ``races`` races (all of them when ``races`` is None).

    ``macros.candidate_races``: the paper drew its candidates from one race (2,034 of them).
    """
    if races is None:
        return primitives
    if isinstance(races, bool) or not isinstance(races, int) or races < 1:
        raise ConfigError(
            f"macros.candidate_races must be null (every race) or a whole number >= 1, got {races!r}"
        )
    bounds = primitives.race_bounds()
    if races >= len(bounds) - 1:
        return primitives
    from macrolab.primitives import Primitives

    end = int(bounds[races])
    return Primitives(
        primitives.movement_names,
        primitives.movements[:end],
        primitives.duration_ms[:end],
        primitives.race[:end],
    )


def read_wheel(library: Any, path: Path, lock: Any) -> Any:
    """``library`` with its wheel re-read for ``macros.device_wheel_lock`` device units to lock.

    Only for a file on the paper's device scale (``units: device``): its wheel values were
    converted with :data:`macrolab.units.DEVICE_STEER_HALF_RANGE` units to full lock; another
    reading scales the converted steer by that over ``lock`` (50: Table 1's w=40/60 is +-0.2).
    """
    from macrolab.units import DEVICE_STEER_HALF_RANGE

    if lock is None:
        return library
    if isinstance(lock, bool) or not isinstance(lock, int | float) or not lock > 0:
        raise ConfigError(
            f"macros.device_wheel_lock must be null or a number of device units > 0, got {lock!r}"
        )
    import yaml

    units = (yaml.safe_load(path.read_text(encoding="utf-8-sig")) or {}).get("units")
    if units != "device":
        raise ConfigError(
            f"macros.device_wheel_lock applies to a library on the device scale (units: device); "
            f"{path} is in {units or 'normalised'} units"
        )
    if "steer" not in library.movement_names:
        return library
    column = list(library.movement_names).index("steer")
    gain = DEVICE_STEER_HALF_RANGE / float(lock)
    for macro in library.macros:
        macro.movements[:, column] = np.clip(macro.movements[:, column] * gain, -1.0, 1.0)
    library.metadata["device_wheel_lock"] = float(lock)
    return library


def checked_settings(settings: Mapping[str, Any], *, env: Any = None, app: str = "main") -> Any:
    """Stage 0, checked settings: a job's (``app="main"``) or a ``macrolab-train`` run's
    (``app="train"``) every value checked and its simulator built, before any work.

    In order: the keys and what the schema's types cannot say (ranges, seeds; the keys again
    for settings made without Hydra), the tracking store, every component's config, the
    simulator (``env``, built for an earlier job with the same simulator config, saves building
    it again); then for the main job its track section, each training part built once, a
    library file read and the run's size. A user error is one line, with nothing written (no
    demonstration, macros, run folder or MLflow run). The job, a multirun's check of every job
    before the first starts, and ``macrolab-train`` all call this; it returns the simulator.
    """
    if app == "train":
        _check_train_values(settings)
    else:
        _check_main_values(settings)
    tracking = settings.get("tracking") or {}
    if tracking.get("enabled", app != "train") and tracking.get("uri"):
        tr.check_store(str(tracking["uri"]))  # before any demonstration or job folder
    for kind in registry.KINDS:
        if isinstance(settings.get(kind), Mapping):
            registry.check_config(kind, settings[kind], supplied=CONTEXT_PARAMETERS[kind])
    env = registry.build("simulator", settings["simulator"]) if env is None else env
    if app == "train":
        return env  # train() builds its parts, with its own checks (execution.setup)
    if not isinstance(env.unwrapped, TrackSimulator):
        missing = [name for name in ("track", "section_length_m") if name not in dir(env.unwrapped)]
        raise ConfigError(
            f"simulator {settings['simulator'].get('name')!r} has no {' or '.join(missing)}: "
            "the main job compares paths on a track section (docs/experiment.md); "
            "train on it with macrolab-train instead"
        )
    _build_training_parts(settings, env)
    return env


def _check_main_values(settings: Mapping[str, Any]) -> None:
    """The main job's keys (:class:`MainSchema`) and the ranges its types cannot say."""
    require_keys(settings, schema_keys(MainSchema))
    for key in ("seed", "demo_seed"):
        require_seed(settings.get(key), key=key)
    positive_int(settings, "k")
    positive_number(settings, "eps_duration_ms")
    require_keys(
        settings.get("evaluation") or {}, schema_keys(EvaluationSchema), where="evaluation"
    )
    beam = (settings.get("evaluation") or {}).get("beam_search") or {}
    if beam.get("enabled", False):
        beam_settings(beam)


def _check_train_values(settings: Mapping[str, Any]) -> None:
    """``macrolab-train``'s keys (:class:`TrainSchema`), its seed and its component groups."""
    require_keys(settings, schema_keys(TrainSchema))
    require_seed(settings.get("seed", 0))
    for group in ("simulator", "discretiser", "reward", "learner"):
        if not isinstance(settings.get(group), dict):
            raise ConfigError(f"{group} must be a config group, e.g. {group}=<name>")


def _build_training_parts(settings: Mapping[str, Any], env: Any) -> None:
    """Build every training part from its config once, read a library file and size the run,
    so a bad value stops the job in one line before any work."""
    from macrolab.config import check_training_resources
    from macrolab.execution.training import TrainingSettings
    from macrolab.simulators.common import track_scales, wrapper_attr

    TrainingSettings.from_config(settings["training"])
    base = env.unwrapped
    section = float(base.section_length_m)
    features = tuple(wrapper_attr(env, "feature_names", ()))
    registry.build(
        "discretiser",
        settings["discretiser"],
        feature_names=features,
        section_length_m=section,
        track_scales=track_scales(env),
    )
    registry.build("reward", settings["reward"], section_length_m=section)
    registry.build("learner", settings["learner"], n_states=1, n_macros=1)
    n_macros = settings.get("k")
    if settings["macros"].get("source") == "file":
        n_macros = len(macro_library(settings, None)[0])
    check_training_resources(int(settings["training"]["episodes"]), n_macros=n_macros)


@dataclass(frozen=True)
class JobContext:
    """Where a job runs: its multirun (the sweep folder) if any, its folder, its overrides."""

    multirun: str | None = None
    out_dir: Path | None = None
    overrides: tuple[str, ...] = ()


def _job_context() -> JobContext:
    """The Hydra job this is (an empty context outside Hydra, e.g. ``run_job`` from Python)."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return JobContext()
    hydra_cfg = HydraConfig.get()
    if OmegaConf.is_missing(hydra_cfg.runtime, "output_dir"):
        return JobContext()  # composed (hydra.compose), not run by Hydra: no job folder
    out = Path(hydra_cfg.runtime.output_dir)
    overrides = tuple(str(o) for o in (hydra_cfg.overrides.task or ()))
    if str(hydra_cfg.mode).endswith("MULTIRUN"):
        return JobContext(str(hydra_cfg.sweep.dir), out, overrides)
    return JobContext(None, out, overrides)


def open_tracker(
    tracking: Mapping[str, Any], context: JobContext, *, tags: dict[str, str], fallback_name: str
) -> tr.JobTracker | None:
    """The job's MLflow run, after macrolab's conventions (``tracking`` module doc): a child of
    its multirun's parent run, named by its swept values; a single job in its own experiment.
    None with tracking off (``tracking=none``: the job has no MLflow callback either)."""
    if not tracking.get("enabled", True):
        return None
    experiment = str(tracking["experiment"])
    parent = None
    if context.multirun is None:
        experiment = tr.single_job_experiment(experiment)
        kind, keys = "single", None
    else:
        parent = tr.parent_for_job(
            tracking["uri"],
            experiment,
            context.multirun,
            artifact_root=tracking.get("artifact_root"),
        )
        kind, keys = "job", (parent[1] if parent else None)
    return tr.JobTracker(
        tracking["uri"],
        experiment,
        run_name=tr.run_name(context.overrides, keys, fallback_name),
        tags={**tags, tr.RUN_KIND_TAG: kind},
        artifact_root=tracking.get("artifact_root"),
        parent_run_id=parent[0] if parent else None,
        system_metrics=bool(tracking.get("system_metrics", True)),
    )


def open_app_tracker(tracking: Mapping[str, Any], *, kind: str) -> tr.JobTracker:
    """The MLflow run of a ``macrolab-generate`` or ``macrolab-train`` run (``tracking=sqlite``
    or ``tracking=server``; off by default: callers open it only when ``tracking.enabled``):
    run kind ``kind``, named by its overrides."""
    context = _job_context()
    return tr.JobTracker(
        tracking["uri"],
        str(tracking["experiment"]),
        run_name=tr.run_name(context.overrides, None, kind),
        tags={tr.RUN_KIND_TAG: kind},
        artifact_root=tracking.get("artifact_root"),
        system_metrics=bool(tracking.get("system_metrics", True)),
    )


def tracked_training(
    values: Mapping[str, Any], env: Any, library: Path, out: Path
) -> tuple[Any, str | None]:
    """``macrolab-train``'s training: with ``tracking`` on, in an MLflow run of kind ``train``
    (its config as params, the MLflow callback's curves, :func:`log_training`'s results);
    returns (the training result, the run id or None)."""
    from macrolab.execution.training import train

    tracking = values.get("tracking") or {}
    tracker = open_app_tracker(tracking, kind="train") if tracking.get("enabled") else None
    extra = []
    if tracker is not None:
        from macrolab.experiment.mlflow_callback import MLflowCallback

        tracker.log_params({k: v for k, v in values.items() if k not in ("paths", "tracking")})
        extra.append(MLflowCallback(tracker))
    with tracker if tracker is not None else contextlib.nullcontext():
        result = train(
            simulator=env,
            discretiser=values["discretiser"],
            reward=values["reward"],
            learner=values["learner"],
            training=values.get("training"),
            library=library,
            seed=values.get("seed", 0),
            out_dir=out,
            callbacks=extra,
            callbacks_config=values.get("callbacks"),
        )
        final = result.final
        log.info("trained %d episodes on the %s path (%.1f s): greedy run %s", result.episodes,
                 result.path_used, result.wall_s,
                 f"{final.section_time_s:.3f} s" if final.completed else "did not finish")  # fmt: skip
        if tracker is not None:
            log_training(tracker, result, env, library)
    return result, tracker.run_id if tracker is not None else None


def training_cost(result: Any) -> dict[str, float]:
    """What training cost, for the main job's and ``macrolab-train``'s runs alike: its wall
    seconds (resumed parts included), ticks per second, and ticks simulated."""
    return {
        "train/wall_s": float(result.whole_wall_s),
        "train/ticks_per_s": float(result.ticks_per_s),
        "train/ticks": float(result.curves.ticks.sum()),
    }


def log_training(tracker: tr.JobTracker, result: Any, env: Any, library_path: Path) -> None:
    """A training run's greedy evaluation (``eval/*``), files and policy model into its MLflow
    run (``macrolab-train``; its curves come from the MLflow callback)."""
    final = result.final
    tracker.log_metrics(
        {
            tr.EVAL_COMPLETED: float(final.completed),
            tr.EVAL_SECTION_TIME: float(final.section_time_s) if final.completed else None,
            "eval/decisions": float(final.decisions),
            **training_cost(result),
        },
        missing={tr.EVAL_SECTION_TIME: "the greedy run did not finish the section"},
    )
    for name, path in result.files.items():
        if name != "checkpoint" and Path(path).exists():
            tracker.log_artifact(path, "training")
    _log_policy(tracker, result, env, library_path, Path(result.files["q_table"]).parent)


def keep_once(tracker: tr.JobTracker, out_dir: Path, logged: list[Path]) -> None:
    """Artifacts are stored once: remove the job folder's copies of what the run logged, and
    leave a link ``artifacts`` to the run's artifact folder (a local store) or ``mlflow_run.json``
    (the run's id and store) in their place (only for a tracked job)."""
    import shutil
    from urllib.parse import unquote

    run_id = tracker.run_id
    for path in logged:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    for folder in sorted({p.parent for p in logged if p.parent != out_dir}, reverse=True):
        with contextlib.suppress(OSError):
            folder.rmdir()  # empty now (a kept checkpoint keeps its folder)
    artifact_uri = str(tracker.artifact_uri)
    link = out_dir / "artifacts"
    if artifact_uri.startswith("file:"):
        link.unlink(missing_ok=True)
        link.symlink_to(Path(unquote(urlparse(artifact_uri).path)), target_is_directory=True)
    else:
        atomic_write_text(
            out_dir / "mlflow_run.json",
            json.dumps({"run_id": run_id, "artifact_uri": artifact_uri, "tracking_uri":
                        tracker.uri}, indent=2) + "\n",
        )  # fmt: skip


# -- the job as stages: checked settings -> demonstrate -> macros -> train -> evaluate -> track
@dataclass(frozen=True)
class Job:
    """Checked settings: the composed config as plain values, and where the job runs."""

    settings: dict[str, Any]
    env: Any
    context: JobContext
    out_dir: Path
    cache_dir: Path
    began: float
    cpu_began: float

    @property
    def arm(self) -> str:
        return str(self.settings["arm"])

    @property
    def seed(self) -> int:
        return int(self.settings["seed"])

    @property
    def evaluation(self) -> dict[str, Any]:
        return dict(self.settings.get("evaluation") or {})

    @property
    def deadband(self) -> float:
        return float(self.evaluation.get("zigzag_deadband", 0.05))


@dataclass
class Demonstration:
    """The demonstrate stage's output: the cached demonstration and the demonstrator's
    passages through the section, with their metrics (``demo/*``)."""

    collected: Any
    reference: SectionReference
    metrics: dict[str, float]
    missing: dict[str, str]
    seconds: float


@dataclass
class Macros:
    """The macros stage's output: the arm's library, saved, and what it allows (beam search)."""

    library: Any
    path: Path
    metrics: dict[str, float]
    beam: dict[str, Any] | None
    seconds: float


@dataclass
class Trained:
    """The train stage's output: the training result and the learner's own section-time
    curve (guided episodes and exploring starts left out)."""

    result: Any
    curve: np.ndarray
    seconds: float


@dataclass
class Evaluated:
    """The evaluate stage's output: the job's metrics (every stage's, for ``result.json``)."""

    metrics: dict[str, float]
    missing: dict[str, str]
    video: Path | None = None


def job_settings(cfg: DictConfig | Mapping[str, Any]) -> Job:
    """Stage 0: the settings checked and the simulator built (:func:`checked_settings`), and
    where the job runs (its folder made only now, after every check)."""
    began, cpu_began = time.perf_counter(), cpu_seconds()
    settings = to_container(cfg)
    settings.pop("hydra", None)
    env = checked_settings(settings)
    context = _job_context()
    out_dir = Path(settings["paths"].get("output_dir") or context.out_dir or ".").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    cache_dir = Path(settings["paths"]["cache_dir"]).resolve()
    return Job(settings, env, context, out_dir, cache_dir, began, cpu_began)


def demonstrate(job: Job) -> Demonstration:
    """Stage 1: the demonstration (cached), the demonstrator on the section, its metrics."""
    t0 = time.perf_counter()
    settings = job.settings
    progress = bool(settings["training"].get("progress", True))
    collected = demonstrations(settings, job.cache_dir, progress=progress)
    reference = section_reference(collected, job.env, zigzag_deadband=job.deadband)
    times = reference.times_s
    metrics = {
        tr.DEMO_SECTION_TIME: float(np.mean(times)) if len(times) else math.nan,
        "demo/section_time_min_s": float(np.min(times)) if len(times) else math.nan,
        "demo/section_passages": float(len(times)),
        "demo/zigzag": reference.zigzag_per_s,
        "demo/primitives": float(len(collected.primitives)),
        "demo/races": float(collected.primitives.n_races),
    }
    if len(reference.flying_times_s):
        metrics["demo/section_time_flying_s"] = float(np.mean(reference.flying_times_s))
    from macrolab.demonstrations.statistics import attempt_metrics

    metrics.update(attempt_metrics(collected.demo))  # demo/discarded_attempts, ...
    no_passage = (
        "the demonstration has no per-tick states (a primitives file): nothing to time"
        if collected.demo is None
        else "the demonstrator never drove through the whole section"
    )
    missing = {key: no_passage for key in (tr.DEMO_SECTION_TIME, "demo/section_time_min_s",
                                           "demo/zigzag")}  # fmt: skip
    seconds = time.perf_counter() - t0
    log.info("demonstration: %d primitives (%.1f s)", len(collected.primitives), seconds)
    return Demonstration(collected, reference, metrics, missing, seconds)


def make_macros(job: Job, demo: Demonstration) -> Macros:
    """Stage 2: the arm's macro library (generated or read), saved, searched, and Fig. 4."""
    t0 = time.perf_counter()
    library, metrics = macro_library(job.settings, demo.collected, job.cache_dir)
    seconds = time.perf_counter() - t0
    path = job.out_dir / "macro_library.json"
    library.save(path)
    log.info("macros: %d (%.1f s)", len(library), seconds)
    found = _beam_search(job, library, metrics, wait=False)  # busy elsewhere: after training
    figures = job.out_dir / "figures"
    figures.mkdir(exist_ok=True)
    try:
        macro_figure(library, figures / "fig4_macros.png", job.cache_dir,
                     title=f"Fig. 4: 16 of the {len(library)} {job.arm} macros")  # fmt: skip
    except Exception as error:  # figures never fail a run
        log.warning("Fig. 4 not drawn: %s", error)
    return Macros(library, path, metrics, found, seconds)


def _beam_search(
    job: Job, library: Any, metrics: dict[str, float], *, wait: bool = True
) -> dict[str, Any] | None:
    """What the macros allow (``evaluation.beam_search``), into ``metrics``; None when off;
    :data:`SEARCH_BUSY` when another job is searching the same library and not ``wait``."""
    beam = job.evaluation.get("beam_search") or {}
    if not beam.get("enabled", False):
        return None
    t0 = time.perf_counter()
    from macrolab.console import waiting

    with waiting("searching what the macros allow (beam, cells)"):
        found = library_beam_search(job.env, library, job.settings, beam, job.cache_dir, wait=wait)
    if found is None or found is SEARCH_BUSY:
        return found
    best = found["section_time_s"]
    metrics["macros/beam_section_time_s"] = best if best is not None else math.nan
    metrics["time/beam_search_s"] = time.perf_counter() - t0
    log.info("what the macros allow: %s (%.1f s)",
             "no finish" if best is None else f"{best:.3f} s", metrics["time/beam_search_s"])  # fmt: skip
    return found


def train_job(job: Job, macros: Macros, tracker: tr.JobTracker | None) -> Trained:
    """Stage 3: training, with the ``callbacks`` config and, when tracked, MLflow logging."""
    from macrolab.execution.training import train

    settings = job.settings
    extra = []
    if tracker is not None:  # tracking=none: no MLflow callback
        from macrolab.experiment.mlflow_callback import MLflowCallback

        extra.append(MLflowCallback(tracker))
    t0 = time.perf_counter()
    result = train(
        simulator=job.env,
        discretiser=settings["discretiser"],
        reward=settings["reward"],
        learner=settings["learner"],
        training=settings["training"],
        library=macros.library,
        seed=job.seed,
        out_dir=job.out_dir / "training",
        callbacks=extra,
        callbacks_config=settings.get("callbacks"),
    )
    seconds = time.perf_counter() - t0
    # the learner's own episodes from the line: guided ones (training.guide_share) drove the
    # guide, exploring starts (training.exploring_starts) began part-way
    curve = np.asarray(result.curves.section_time_s, dtype=np.float64)[result.from_the_line]
    final = result.final
    log.info("trained %d episodes (%.1f s): greedy run %s", result.episodes, seconds,
             f"{final.section_time_s:.3f} s" if final.completed else "did not finish")  # fmt: skip
    return Trained(result, curve, seconds)


def evaluate_job(job: Job, demo: Demonstration, macros: Macros, trained: Trained) -> Evaluated:
    """Stage 4: the greedy run measured against the demonstrator; Fig. 5 and 6."""
    result, curve = trained.result, trained.curve
    final = result.final
    finished = np.isfinite(curve)
    path = final.path
    metrics = {**demo.metrics, **macros.metrics}
    metrics.update({
        tr.EVAL_COMPLETED: float(final.completed),
        tr.EVAL_LATERAL_DEV: lateral_deviation_m(path, demo.reference),
        tr.EVAL_ZIGZAG: zigzag_per_s(path.get("steer", np.zeros(0)),
                                     path.get("time_s", np.zeros(0)), job.deadband),
        "eval/off_track": float(final.off_track),
        "eval/decisions": float(final.decisions),
        "eval/progress_m": float(np.nanmax(path["progress_m"]))
        if len(path.get("progress_m", [])) else 0.0,
        "train/best_section_time_s": float(np.min(curve[finished])) if finished.any() else math.nan,
        "train/completion_rate": float(finished.mean()) if len(curve) else math.nan,
        "train/last1000_completion_rate": float(finished[-1000:].mean())
        if len(curve) else math.nan,
        "train/guided_episodes": float(result.guided.sum()),
        "train/exploring_start_episodes": float(result.exploring.sum()),
        **training_cost(result),
    })  # fmt: skip
    if final.completed:
        metrics[tr.EVAL_SECTION_TIME] = float(final.section_time_s)
    metrics[OBJECTIVE] = objective_s(
        metrics.get(tr.EVAL_SECTION_TIME),
        metrics["eval/progress_m"],
        float(job.env.unwrapped.section_length_m),
        float(job.settings["training"].get("max_episode_s", 60.0)),
    )
    missing = {
        **demo.missing,
        tr.EVAL_SECTION_TIME: "the greedy run did not finish the section",
        tr.EVAL_LATERAL_DEV: "the greedy run has fewer than 2 path samples, or the "
        "demonstrator no path on the section",
        tr.EVAL_ZIGZAG: "the greedy run has fewer than 2 path samples",
        "train/best_section_time_s": "no training episode finished the section",
        "macros/beam_section_time_s": "neither search found a macro sequence that finishes "
        "the section",
    }
    _draw_run_figures(job.out_dir / "figures", job.arm, curve, path, demo.reference, job.env,
                      job.evaluation)  # fmt: skip
    return Evaluated(metrics, missing, _film(job, macros, result))


def _film(job: Job, macros: Macros, result: Any) -> Path | None:
    """``tracking.video=true``: the greedy evaluation filmed into the job folder."""
    if not job.settings["tracking"].get("video", False):
        return None
    from macrolab.wrappers import film_evaluation

    try:
        return Path(film_evaluation(job.settings, macros.library, result, job.out_dir / "video"))
    except Exception as error:  # like the figures, a video never fails a run
        log.warning("no video of the evaluation: %s", error)
        return None


def track_start(job: Job, tracker: tr.JobTracker, demo: Demonstration) -> None:
    """Stage 5, first part, as the run opens (so a run that fails later has them): the config,
    the overrides, the demonstration as a dataset, its path on the section."""
    settings = job.settings
    tracker.log_params({k: v for k, v in settings.items() if k not in ("paths", "tracking")})
    tracker.log_text(tr.mask_uri(OmegaConf.to_yaml(OmegaConf.create(settings))), "config.yaml")
    tracker.log_text(yaml_list(job.context.overrides), "hydra/overrides.yaml")
    tracker.set_tags({"output_dir": str(job.out_dir)})
    collected = demo.collected
    tracker.log_dataset(collected.demo_path or collected.primitives_path,
                        name=f"demonstration {demonstration_key(settings)}",
                        context="demonstration")  # fmt: skip
    tracker.log_text(
        columns_csv(demo.reference.paths[0]) if demo.reference.paths else "", "demo/path.csv"
    )


def track(
    job: Job,
    tracker: tr.JobTracker,
    macros: Macros,
    trained: Trained,
    evaluated: Evaluated,
) -> list[Path]:
    """Stage 5: the job's metrics, files, policy and figures into its MLflow run (the training
    callback logged the curves); return the job-folder files now in the artifact store."""
    tracker.log_metrics(evaluated.metrics, missing=evaluated.missing)
    if not trained.result.final.completed:
        tracker.log_metric(
            tr.EVAL_SECTION_TIME, None, missing=evaluated.missing[tr.EVAL_SECTION_TIME]
        )
    logged = [macros.path]
    tracker.log_artifact(macros.path, "macros")
    if macros.beam is not None:
        tracker.log_text(json.dumps(macros.beam), "macros/beam_search.json")
    result = trained.result
    tracker.set_tags({"training_path": result.path_used})
    for name, path in result.files.items():
        if name != "checkpoint" and Path(path).exists():
            tracker.log_artifact(path, "training")
            logged.append(Path(path))
    _log_policy(tracker, result, job.env, macros.path, job.out_dir)
    if evaluated.video is not None:
        tracker.log_artifact(evaluated.video, "video")
        logged.append(evaluated.video)
    figures = job.out_dir / "figures"
    tracker.log_artifact(figures, "figures")
    logged.append(figures)
    return logged


def write_job_result(job: Job, metrics: Mapping[str, float], seconds: Mapping[str, float]) -> Path:
    """``result.json`` in the job folder: the arm, seed, metrics and stage times."""
    summary = {"arm": job.arm, "seed": job.seed, "metrics": dict(metrics), "seconds": dict(seconds)}
    path = job.out_dir / "result.json"
    atomic_write_text(path, json.dumps(summary, indent=2, default=str) + "\n")
    return path


def run_job(cfg: DictConfig | Mapping[str, Any]) -> JobResult:
    """Run one job of the experiment (see the module doc) and return its measurements."""
    job = job_settings(cfg)
    demo = demonstrate(job)  # before the MLflow run opens: a bad demonstration leaves no run
    tracker = open_tracker(job.settings["tracking"], job.context, tags=job_tags(job),
                           fallback_name=f"{job.arm}-seed{job.seed}")  # fmt: skip
    with tracker if tracker is not None else contextlib.nullcontext():
        if tracker is not None:
            track_start(job, tracker, demo)
        macros = make_macros(job, demo)
        trained = train_job(job, macros, tracker)
        if macros.beam is SEARCH_BUSY:  # another job searched while this one trained
            macros.beam = _beam_search(job, macros.library, macros.metrics)
        evaluated = evaluate_job(job, demo, macros, trained)
        logged = track(job, tracker, macros, trained, evaluated) if tracker is not None else []
        job.env.close()  # the job's simulator process (TORCS), if any, ends with the job
        result = trained.result  # its resumed_*: the training done before a stop, if resumed
        seconds = {"demonstrate": demo.seconds, "macros": macros.seconds,
                   "train": trained.seconds + result.resumed_wall_s,
                   "resumed": result.resumed_wall_s,
                   "total": time.perf_counter() - job.began + result.resumed_wall_s,
                   "cpu": cpu_seconds() - job.cpu_began + result.resumed_cpu_s}  # fmt: skip
        result_file = write_job_result(job, evaluated.metrics, seconds)
        if tracker is not None:
            tracker.log_metrics({f"time/{k}_s": v for k, v in seconds.items()})
            tracker.log_artifact(result_file)
            keep_once(tracker, job.out_dir, [*logged, result_file])
    run_id = tracker.run_id if tracker is not None else None
    return JobResult(job.arm, job.seed, evaluated.metrics, run_id, job.out_dir, seconds)


def job_tags(job: Job) -> dict[str, str]:
    """The job's run tags (:func:`tracking.run_tags`; no selection stage for a library file)."""
    settings = job.settings
    tags = tr.run_tags(settings, multirun=job.context.multirun)
    if settings["macros"].get("source") != "generate":
        tags["selector"] = tags["distance"] = "none"
    return tags


def _log_policy(
    tracker: tr.JobTracker, result: Any, env: Any, library_path: Path, out_dir: Path
) -> None:
    """The greedy policy as an MLflow pyfunc model (``policy/``; see :mod:`.policy_model`)."""
    import shutil
    import tempfile

    from macrolab.experiment.policy_model import POLICY_ARTIFACT_PATH, save_policy_model

    staging = Path(tempfile.mkdtemp(prefix=".policy-", dir=out_dir))
    try:
        model = save_policy_model(
            staging,
            q=result.q,
            discretiser=result.discretiser,
            feature_names=tuple(env.unwrapped.feature_names),
            library_path=library_path,
        )
        tracker.log_artifact(model, POLICY_ARTIFACT_PATH)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def yaml_list(items: Any) -> str:
    """A list as YAML (Hydra's ``overrides.yaml`` form)."""
    import yaml

    return yaml.safe_dump([str(item) for item in items], default_flow_style=False)


def _draw_run_figures(
    folder: Path,
    arm: str,
    curve: np.ndarray,
    path: Mapping[str, np.ndarray],
    reference: SectionReference,
    env: Any,
    evaluation: Mapping[str, Any],
) -> None:
    import matplotlib.pyplot as plt

    from macrolab.experiment.figures import paths_figure, section_time_figure

    demo_time = float(np.mean(reference.times_s)) if len(reference.times_s) else None
    try:
        fig = section_time_figure({arm: [curve]}, demonstrator_s=demo_time)
        atomic_save_figure(folder / "fig5_section_time.png", fig, dpi=110)
        plt.close(fig)
        outline = track_outline(env)
        paths = {}
        if reference.paths:
            paths["demonstrator"] = (reference.paths[0]["x"], reference.paths[0]["y"])
        if len(path.get("x", [])):
            paths[arm] = (path["x"], path["y"])
        driven = np.asarray(path.get("progress_m", [0.0]), dtype=np.float64)
        short = float(env.unwrapped.section_length_m) - float(np.nanmax(driven, initial=0.0))
        note = f" (did not finish: {short:.0f} m short)" if short > 1e-6 else ""
        fig = paths_figure(outline, paths, section=section_marks(env),
                           zoom_to_section=bool(evaluation.get("fig6_zoom", True)),
                           title=f"Fig. 6: greedy path ({arm}) and the demonstrator's{note}")  # fmt: skip
        atomic_save_figure(folder / "fig6_paths.png", fig, dpi=110)
        plt.close(fig)
    except Exception as error:  # figures never fail a run
        log.warning("Fig. 5/6 not drawn: %s", error)


def track_outline(env: Any) -> dict[str, np.ndarray]:
    """Centreline and edges of the simulator's track, for Fig. 6."""
    track = env.unwrapped.track
    left, right = track.edges(step_m=2.0)
    return {"centre": track.sample(step_m=2.0)[:, :2], "left": left, "right": right}


def section_marks(env: Any) -> dict[str, np.ndarray]:
    """World points of the section's start and end."""
    from macrolab.execution.setup import simulator_attr

    base = env.unwrapped
    track = base.track
    start = float(simulator_attr(env, "start_m", 0.0))
    end = (start + float(base.section_length_m)) % track.length_m
    return {
        "start": np.asarray(track.pose_at(start)[:2]),
        "end": np.asarray(track.pose_at(end)[:2]),
    }
