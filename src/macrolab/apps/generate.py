"""``macrolab-generate``: the Macro-Action Generation Stage from a primitive-action CSV.

    macrolab-generate                                  # the bundled example, K=40, maximin + diff
    macrolab-generate input=my_primitives.csv k=40 eps_duration_ms=1500
    macrolab-generate distance=dtw selector=kmedoids seed=3 output=libraries/run3
    macrolab-generate -m selector=maximin,kmedoids,random   # a Hydra multirun

Writes the macro library (``macro_library.json``), a Fig. 4 style figure (``macros.png``) into
the run's output folder and prints a one-screen summary. A bad file or config stops with one
line before anything is written.
"""

from __future__ import annotations

import importlib.resources
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig

from macrolab import registry
from macrolab.apps.hydra_app import hydra_app, resolved
from macrolab.config import (
    GenerateSchema,
    positive_int,
    positive_number,
    require_keys,
    require_seed,
    schema_keys,
)
from macrolab.errors import ConfigError, DataFileError

log = logging.getLogger(__name__)

if TYPE_CHECKING:  # the stage imports numba (about 1 s): not for --help
    from macrolab.generation.stage import GenerationResult


def _driving_movements() -> tuple[str, ...]:
    """macrolab.units' movement names, imported when needed: units imports numpy (0.1-0.3 s),
    which ``--help`` does not need."""
    from macrolab.units import DRIVING_MOVEMENTS

    return DRIVING_MOVEMENTS


@dataclass(frozen=True)
class GenerateSettings:
    """The validated settings of one ``macrolab-generate`` run."""

    input: Path
    output: Path | None
    k: int
    eps_duration_ms: float
    seed: int
    distance: dict[str, Any]
    selector: dict[str, Any]
    library_file: str
    figure_file: str | None
    figure_max_macros: int | None
    movement_scale: Any = "none"
    movement_names: tuple[str, ...] = field(default_factory=_driving_movements)
    tracking: dict[str, Any] | None = None  # tracking=sqlite|server: an MLflow run


def example_csv() -> Path:
    """The bundled example primitive CSV: one scripted race on E-Track 5 (see generation.examples)."""
    from macrolab.generation.examples import EXAMPLE_RESOURCE  # numpy and more: not for --help

    return Path(str(importlib.resources.files("macrolab").joinpath(EXAMPLE_RESOURCE)))


def settings_from_config(cfg: DictConfig | Mapping[str, Any]) -> GenerateSettings:
    """Validate a composed ``generate`` config (keys, ranges, components, input) before work."""
    from macrolab.generation.stage import MOVEMENT_SCALES, check_components, movement_divisors

    values = resolved(cfg)
    require_keys(values, schema_keys(GenerateSchema))  # settings made without Hydra
    k = positive_int(values, "k")
    eps = positive_number(values, "eps_duration_ms")
    seed = values.get("seed", 0)
    require_seed(seed)
    for group in ("distance", "selector"):
        if not isinstance(values.get(group), dict):
            raise ConfigError(f"{group} must be a config group, e.g. {group}=<name>")
    check_components(values["distance"], values["selector"])
    # Constructing checks the values too (e.g. dtw's window_ticks); it is cheap.
    registry.build("distance", values["distance"])
    registry.build("selector", values["selector"])
    input_path = example_csv() if values.get("input") is None else Path(str(values["input"]))
    input_path = input_path.expanduser().absolute()
    if not input_path.is_file():
        problem = "is a folder" if input_path.is_dir() else "no such file"
        raise DataFileError(input_path, f"{problem} (input= expects a primitive-action CSV)")
    output = values.get("output")
    library_file = _file_name(values.get("library_file"), "library_file", required=True)
    figure_file = _file_name(values.get("figure_file"), "figure_file", required=False)
    scale = values.get("movement_scale", "none")
    if not (scale is None or scale in MOVEMENT_SCALES or isinstance(scale, dict)):
        raise ConfigError(
            f"movement_scale must be one of {', '.join(MOVEMENT_SCALES)} or a mapping "
            f"{{movement: divisor}}, got {scale!r}"
        )
    names = values.get("movement_names", list(_driving_movements()))
    if (
        not isinstance(names, list)
        or not names
        or not all(isinstance(n, str) and n for n in names)
        or len(set(names)) != len(names)
    ):
        raise ConfigError(f"movement_names must be a list of distinct column names, got {names!r}")
    if isinstance(scale, dict):
        # the same checks the stage makes, here so that they come before any work
        import numpy as np

        from macrolab.primitives import Primitives

        no_rows = Primitives(
            tuple(names),
            np.zeros((0, len(names)), np.float32),
            np.zeros(0, np.int32),
            np.zeros(0, np.int32),
        )
        movement_divisors(no_rows, scale)
    max_macros = values.get("figure_max_macros")
    if max_macros is not None:
        max_macros = positive_int(values, "figure_max_macros")
    return GenerateSettings(
        input=input_path,
        output=None if output is None else Path(str(output)).expanduser().absolute(),
        k=k,
        eps_duration_ms=eps,
        seed=seed,
        distance=values["distance"],
        selector=values["selector"],
        library_file=library_file,
        figure_file=figure_file,
        figure_max_macros=max_macros,
        movement_scale=scale,
        movement_names=tuple(names),
        tracking=values.get("tracking"),
    )


def run(
    settings: GenerateSettings, output_dir: Path, *, echo: Callable[[str], None] = print
) -> GenerationResult:
    """Read, generate, select, write the library and figure, print the summary."""
    from macrolab.generation.stage import generate_library

    started = time.perf_counter()
    from macrolab.generation.primitive_csv import read_primitive_csv

    primitives = read_primitive_csv(settings.input, settings.movement_names)
    read_s = time.perf_counter() - started
    result = generate_library(
        primitives,
        k=settings.k,
        eps_duration_ms=settings.eps_duration_ms,
        distance=settings.distance,
        selector=settings.selector,
        seed=settings.seed,
        source=str(settings.input),
        movement_scale=settings.movement_scale,
    )
    result.seconds = {"read": read_s, **result.seconds}
    log.info("read %s: %d primitives (%.1f s)", settings.input.name, len(primitives), read_s)
    log.info("selected %d of %d candidates by %s over %s (%.1f s)", len(result.library),
             len(result.candidates), settings.selector["name"], settings.distance["name"],
             sum(v for k, v in result.seconds.items() if k != "read"))  # fmt: skip

    output_dir.mkdir(parents=True, exist_ok=True)
    library_path = output_dir / settings.library_file
    started = time.perf_counter()
    result.library.save(library_path)
    result.seconds["write"] = time.perf_counter() - started
    figure_path = None
    if settings.figure_file is not None:
        started = time.perf_counter()
        from macrolab.generation.figures import plot_macros

        figure_path = plot_macros(
            result.library,
            output_dir / settings.figure_file,
            max_macros=settings.figure_max_macros,
            title=(
                f"{_shown(len(result.library), settings.figure_max_macros)} macro-actions: "
                f"{settings.selector['name']} over {settings.distance['name']}, "
                f"{settings.input.name}"
            ),
        )
        result.seconds["figure"] = time.perf_counter() - started
    echo(summary(settings, primitives_info(result), result, library_path, figure_path))
    _track(settings, result, library_path, figure_path, echo)
    return result


def _track(
    settings: GenerateSettings,
    result: GenerationResult,
    library_path: Path,
    figure_path: Path | None,
    echo: Callable[[str], None],
) -> None:
    """With ``tracking=sqlite`` (or ``server``): the run as an MLflow run of its own."""
    if not (settings.tracking or {}).get("enabled", False):
        return
    from macrolab.experiment import pipeline

    with pipeline.open_app_tracker(settings.tracking or {}, kind="generate") as tracker:
        tracker.log_params({"k": settings.k, "eps_duration_ms": settings.eps_duration_ms,
                            "seed": settings.seed, "distance": settings.distance,
                            "selector": settings.selector, "input": str(settings.input),
                            "movement_scale": settings.movement_scale})  # fmt: skip
        tracker.log_dataset(settings.input, name=settings.input.name, context="primitives")
        metadata = result.library.metadata
        tracker.log_metrics({"macros/candidates": float(len(result.candidates)),
                             "macros/selected": float(len(result.library)),
                             "demo/primitives": float(metadata["n_primitives"]),
                             **{f"time/{k}_s": v for k, v in result.seconds.items()}})  # fmt: skip
        tracker.log_artifact(library_path, "macros")
        if figure_path is not None:
            tracker.log_artifact(figure_path, "figures")
    echo(f"  mlflow run  {tracker.run_id} ({settings.tracking['uri']})")


def primitives_info(result: GenerationResult) -> dict[str, Any]:
    metadata = result.library.metadata
    return {"n": metadata["n_primitives"], "races": metadata["n_races"]}


def summary(
    settings: GenerateSettings,
    info: Mapping[str, Any],
    result: GenerationResult,
    library_path: Path,
    figure_path: Path | None,
) -> str:
    """The one-screen summary printed at the end of a run."""
    library = result.library
    durations = [macro.total_ms for macro in library.macros]
    lengths = [len(macro) for macro in library.macros]
    distinct = len({(m.movements.tobytes(), m.duration_ms.tobytes()) for m in library.macros})
    phases = "  ".join(f"{name} {seconds:.3f}s" for name, seconds in result.seconds.items())
    races = "race" if info["races"] == 1 else "races"
    lines = [
        f"macrolab-generate  {settings.input}",
        f"  primitives  {info['n']:,} in {info['races']} {races} "
        f"(movements: {', '.join(library.movement_names)})",
        f"  candidates  {len(result.candidates):,} spans of <= {settings.eps_duration_ms:g} ms",
        f"  selected    {len(library)} by {settings.selector['name']} over "
        f"{settings.distance['name']} (seed {settings.seed}); {distinct} distinct; "
        f"{min(lengths)}-{max(lengths)} primitives, {min(durations)}-{max(durations)} ms",
        f"  seconds     {phases}",
        f"  library     {library_path}",
    ]
    if figure_path is not None:
        lines.append(f"  figure      {figure_path}")
    return "\n".join(lines)


@hydra_app("generate", check_job=settings_from_config, kinds=("distance", "selector"))
def main(cfg: DictConfig) -> None:
    """Hydra task: validate, then run into ``output`` or the Hydra run folder."""
    settings = settings_from_config(cfg)
    run(settings, settings.output or _hydra_run_dir() or Path.cwd())


def _shown(k: int, max_macros: int | None) -> str:
    return f"{max_macros} of {k}" if max_macros is not None and max_macros < k else str(k)


def _file_name(value: Any, key: str, *, required: bool) -> str | None:
    if value is None and not required:
        return None
    if not isinstance(value, str) or not value or Path(value).name != value:
        raise ConfigError(f"{key} must be a plain file name, got {value!r}")
    return value


def _hydra_run_dir() -> Path | None:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    return Path(HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
