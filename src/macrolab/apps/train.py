"""``macrolab-train``: the Macro-Action Execution Stage from a macro library file.

    macrolab-train library=outputs/generate/.../macro_library.json        # 8,000 MC episodes
    macrolab-train library=pkg://macrolab.conf/macro_libraries/human_table1.yaml seed=2
    macrolab-train library=lib.json learner=q_learning discretiser=quantile
    macrolab-train library=lib.json training.resume=outputs/train/.../checkpoint.npz
    macrolab-train -m library=lib.json seed=0,1,2,3,4                       # a Hydra multirun

Writes ``q_table.npz``, ``curves.csv`` / ``curves.npz``, ``evaluation.json``, ``eval_path.csv``
and ``checkpoint.npz`` into the run's output folder and prints a summary. Bad input stops with
one line before any episode runs; Ctrl-C saves a checkpoint and says how to resume.
"""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig

from macrolab.apps.hydra_app import hydra_app
from macrolab.config import to_container
from macrolab.errors import ConfigError, DataFileError
from macrolab.files import resolve_package_path

if TYPE_CHECKING:  # training imports gymnasium and numba (about 1 s): not for --help
    from macrolab.execution.training import TrainingResult

from macrolab import INTERRUPTED_EXIT_CODE  # noqa: E402

log = logging.getLogger(__name__)


def resolve_library_path(value: Any) -> Path:
    """A library path from config: ``pkg://package/relative/path`` or a file path."""
    if value is None or value == "???":
        raise ConfigError("missing required value 'library' (set it: library=path/to/library.json)")
    text = str(value)
    try:
        return resolve_package_path(text).absolute()
    except ModuleNotFoundError as error:
        raise DataFileError(text, f"no installed package {error.name!r}") from None


def run(
    cfg: DictConfig | Mapping[str, Any],
    output_dir: str | Path,
    *,
    echo: Callable[[str], None] = print,
) -> TrainingResult:
    """Validate the composed ``train`` config, train, write results, print a summary."""

    values = to_container(cfg)
    values.pop("hydra", None)
    from macrolab.experiment import pipeline

    env = pipeline.checked_settings(values, app="train")
    library = resolve_library_path(values.get("library"))
    out = Path(values["output"]) if values.get("output") else Path(output_dir)
    # tracking=sqlite|server: an MLflow run (tracking=none by default)
    result, run_id = pipeline.tracked_training(values, env, library, out)
    echo(summary(result, library))
    if run_id is not None:
        echo(f"mlflow run   {run_id} ({values['tracking']['uri']})")
    return result


def summary(result: TrainingResult, library: Path) -> str:
    """A one-screen summary of a finished training run."""
    from macrolab.protocols import FeatureDiscretiser  # here: the module loads fast for --help

    final = result.final
    curves = result.curves
    own = result.from_the_line  # neither guided nor an exploring start
    finished = (curves.finished & own).sum()
    best = float(curves.section_time_s[curves.finished & own].min()) if finished else math.nan
    time_text = f"{final.section_time_s:.3f} s" if final.completed else "did not finish"
    if not final.completed and final.off_track:
        time_text += " (left the track)"
    lines = [
        f"library      {library} ({result.q.shape[1]} macros)",
        f"states       {result.q.shape[0]} ({', '.join(result.discretiser.features)})"
        if isinstance(result.discretiser, FeatureDiscretiser)
        else f"states       {result.q.shape[0]}",
        f"episodes     {result.episodes} on the {result.path_used} path, "
        f"{int(curves.ticks.sum()):,} simulator ticks, {result.wall_s:.1f} s, "
        f"{result.ticks_per_s:,.0f} ticks/s",
        f"finished     {int(finished)} of {int(own.sum())} training episodes from the line"
        + (f", best {best:.3f} s" if finished else ""),
        f"greedy eval  {time_text}, {final.decisions} decisions",
    ]
    lines += [f"wrote        {path}" for path in result.files.values()]
    return "\n".join(lines)


@hydra_app("train")
def _task(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from macrolab.execution.training import TrainingInterrupted

    try:
        run(cfg, HydraConfig.get().runtime.output_dir)
    except TrainingInterrupted as interrupted:
        print(str(interrupted), file=sys.stderr, flush=True)
        raise SystemExit(INTERRUPTED_EXIT_CODE) from None


def main() -> None:
    """Entry point of ``macrolab-train``."""
    _task()


if __name__ == "__main__":
    main()
