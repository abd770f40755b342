"""``macrolab-report``: the comparison table (and figure) from an experiment's MLflow runs.

Reads the runs with ``MlflowClient.search_runs``; by default the latest multirun of the
experiment, grouped by ``arm``. See ``conf/report.yaml`` for the options.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from macrolab.apps.hydra_app import hydra_app
from macrolab.config import require_keys, to_container
from macrolab.errors import ConfigError, MacrolabError
from macrolab.files import atomic_save_figure

REPORT_KEYS = (
    "paths",
    "tracking",
    "multirun",
    "filter",
    "group_by",
    "baseline",
    "treatment",
    "output_dir",
    "curves",
    "claims",
)


def run_report(cfg: DictConfig) -> str:
    """Print and write the report for the configured experiment; return the table text."""
    from macrolab.experiment import report as reporting

    settings = to_container(cfg)
    require_keys(settings, REPORT_KEYS)
    tracking = settings["tracking"]
    if not tracking.get("enabled", True) or not tracking.get("uri"):
        raise ConfigError("tracking is disabled (tracking=none): there are no runs to report")
    uri, experiment = tracking["uri"], tracking["experiment"]
    from macrolab.experiment.tracking import sqlite_path, sqlite_store_problem

    database = sqlite_path(uri)
    if database is not None and not database.exists():  # MLflow would create an empty one
        raise MacrolabError(
            f"no MLflow database at {database}: run macrolab here first, or point "
            "tracking.uri at the database or server that holds the runs"
        )
    problem = None if database is None else sqlite_store_problem(database)
    if problem is not None:
        raise MacrolabError(
            f"tracking store {database} {problem}, so it has no runs to report; move it aside "
            f"(mv {database} {database}.damaged) and point tracking.uri at a whole store"
        )
    group_by = settings["group_by"]
    if isinstance(group_by, str):
        group_by = [group_by]
    multirun = settings["multirun"]
    if multirun == "latest":
        multirun = reporting.latest_multirun(uri, experiment)
    elif multirun in ("all", None, ""):
        multirun = None
    from macrolab.console import waiting

    with waiting("report: reading the runs"):
        records = reporting.load_runs(
            uri, experiment, multirun=multirun, filter_string=settings["filter"] or ""
        )
    if not records:
        where = f" of multirun {multirun}" if multirun else ""
        raise MacrolabError(f"no finished runs{where} in experiment {experiment!r} at {uri}")
    for name in group_by:
        if not any(record.key(name) != "?" for record in records):
            raise ConfigError(
                f"group_by: no run has {name!r}; group by a tag (arm, seed, selector, ...) or "
                "params.<config key> (e.g. params.k)"
            )
    built = reporting.build_report(
        records,
        experiment=experiment if not multirun else f"{experiment} ({Path(multirun).name})",
        group_by=group_by,
        baseline=settings["baseline"],
        treatment=settings["treatment"],
    )
    text = reporting.format_report(built)
    if settings["claims"] and settings["baseline"] != settings["treatment"]:
        claims = reporting.paper_claims(
            records,
            reporting.load_run_curves(uri, records),
            baseline=settings["baseline"],
            treatment=settings["treatment"],
        )
        if claims:
            text += "\n\n" + reporting.format_claims(claims)
    print(text, flush=True)
    out = Path(settings["output_dir"])
    reporting.write_report_files(out, built, text)
    with waiting("report: reading the curves, drawing the figure"):
        curves = (
            reporting.load_curves(uri, records, group_by=group_by) if settings["curves"] else None
        )
        figure = reporting.comparison_figure(built, curves)
    atomic_save_figure(out / "comparison.png", figure, dpi=120)
    print(f"(figure and table written to {out})", flush=True)
    return text


@hydra_app("report")
def main(cfg: DictConfig) -> None:
    """Entry point of ``macrolab-report``."""
    run_report(cfg)


if __name__ == "__main__":
    main()
