"""Hydra callback: prepare the tracking store before jobs start, print the report when they end.

Configured in ``conf/config.yaml`` under ``hydra.callbacks.macrolab_tracking``. It runs in the
launching process (for joblib, submitit and ray alike):

* ``on_multirun_start``: creates the SQLite database once (a copy of a migrated template, see
  :func:`macrolab.experiment.tracking.create_sqlite_store`), before any parallel job can race
  on a fresh database, without importing mlflow (the jobs create the experiment under a file
  lock), and writes the sweep's description (:func:`~macrolab.experiment.tracking.write_sweep`:
  the swept keys, the overrides), from which the first job opens the multirun's parent run
  (each job's run is its child: ``mlflow.parentRunId``); caps numba's threads per job so that joblib
  workers x numba threads do not oversubscribe the cores (``NUMBA_NUM_THREADS``, inherited by
  the workers the launcher starts afterwards).
* ``on_multirun_end``: reads this multirun's runs back from MLflow (tag ``multirun`` = the sweep
  folder) and prints the ``macrolab-report`` table; writes ``report.txt``, ``report.json`` and
  ``comparison.png`` into the sweep folder and logs them, with summary metrics per group
  (``<group>/section_time_s_mean`` ...), to the parent run, which then ends FINISHED. A
  multirun that stops before its end (a failed job, Ctrl-C) leaves its parent FAILED.
"""

from __future__ import annotations

import atexit
import logging
import os
import threading
import time
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from macrolab.experiment.interrupts import resolved_node

log = logging.getLogger(__name__)


def launcher_workers(config: DictConfig) -> int:
    """How many jobs the launcher runs at once on this machine (1 when it cannot tell)."""
    launcher = OmegaConf.select(config, "hydra.launcher", default=None)
    if launcher is None:
        return 1
    target = str(launcher.get("_target_", ""))
    cores = os.cpu_count() or 1
    if "joblib" in target:
        n_jobs = int(launcher.get("n_jobs", -1) or -1)
        return cores if n_jobs < 0 else max(1, n_jobs)
    if "LocalLauncher" in target:  # submitit_local
        return max(1, int(OmegaConf.select(config, "hydra.sweeper.max_batch_size", default=1) or 1))
    return 1


class TrackingCallback(Callback):
    """Prepare MLflow before a multirun; report after it (see the module docstring)."""

    def __init__(self, report: bool = True, group_by: list[str] | None = None) -> None:
        self.report = report
        self.group_by = list(group_by or ["arm"])
        self.parent: tuple[str, str, str] | None = None  # (tracking URI, experiment, sweep folder)
        self.started = 0.0

    # -- before ----------------------------------------------------------------------------
    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)
        workers = launcher_workers(config)
        threads = max(1, (os.cpu_count() or 1) // workers)
        os.environ.setdefault("NUMBA_NUM_THREADS", str(threads))
        os.environ.setdefault("OMP_NUM_THREADS", str(threads))
        os.environ.setdefault("MKL_NUM_THREADS", str(threads))

    def _prepare(self, config: DictConfig) -> None:
        from macrolab.errors import ConfigError
        from macrolab.experiment import tracking as tr

        tracking = resolved_node(config, "tracking")
        if not tracking or not tracking.get("enabled", True):
            return
        if not tracking.get("experiment"):
            raise ConfigError("tracking.experiment must be a non-empty name")
        tr.prepare_database(tracking["uri"])
        self.started = time.perf_counter()
        overrides = [str(o) for o in (OmegaConf.select(config, "hydra.overrides.task") or [])]
        params = resolved_node(config, "hydra.sweeper.params") or {}
        sweep_dir = str(resolved_node(config, "hydra.sweep.dir"))
        tr.write_sweep(
            sweep_dir,
            swept=tr.swept_keys(overrides, {k: str(v) for k, v in params.items()}),
            overrides=overrides,
            description=OmegaConf.select(config, "description", default=None),
        )
        self.parent = (tracking["uri"], tracking["experiment"], sweep_dir)
        atexit.register(self._end_parent, "FAILED")  # unless on_multirun_end ends it first
        if self.report:
            threading.Thread(
                target=prepare_report, args=self.parent[:2], name="macrolab-report", daemon=True
            ).start()

    def _parent_id(self) -> str | None:
        """The parent run the jobs opened (None: no job got as far as MLflow)."""
        from macrolab.experiment.tracking import find_parent_run

        if self.parent is None:
            return None
        found = find_parent_run(*self.parent)
        return found[0] if found else None

    def _end_parent(self, status: str) -> None:
        if self.parent is None:
            return
        from macrolab.experiment.interrupts import sweep_interrupted
        from macrolab.experiment.tracking import end_parent_run

        try:
            if status == "FAILED" and sweep_interrupted(self.parent[2]):
                status = "KILLED"  # Ctrl-C: the jobs' runs are KILLED too
            run_id = self._parent_id()
            if run_id is not None:
                end_parent_run(self.parent[0], run_id, status)
        except Exception as error:  # noqa: BLE001 - at exit, a store that went away
            log.warning("MLflow parent run of %s not closed: %s", self.parent[2], error)
        self.parent = None

    # -- after -----------------------------------------------------------------------------
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        tracking = resolved_node(config, "tracking")
        if not tracking or not tracking.get("enabled", True):
            return
        try:
            if self.report:
                self._report(config, tracking)
        finally:
            self._end_parent("FINISHED")

    def _report(self, config: DictConfig, tracking: dict[str, Any]) -> None:
        from macrolab.console import waiting
        from macrolab.experiment import report as reporting
        from macrolab.experiment import tracking as tr
        from macrolab.files import atomic_save_figure

        sweep_dir = str(resolved_node(config, "hydra.sweep.dir"))
        began = time.perf_counter()
        with waiting("report: reading the runs"):
            records = reporting.load_runs(
                tracking["uri"], tracking["experiment"], multirun=sweep_dir
            )
        if not records:
            print(f"macrolab report: no finished runs recorded for {sweep_dir}", flush=True)
            return
        built = reporting.build_report(
            records, experiment=tracking["experiment"], group_by=self.group_by
        )
        text = reporting.format_report(built)
        print("\n" + text, flush=True)
        out = Path(sweep_dir)
        reporting.write_report_files(out, built, text)
        figure_path = out / "comparison.png"
        try:
            with waiting("report: reading the curves, drawing the figure"):
                curves = reporting.load_curves(tracking["uri"], records, group_by=self.group_by)
                figure = reporting.comparison_figure(built, curves)
            atomic_save_figure(figure_path, figure, dpi=120)
        except Exception as error:  # a figure must not hide the table
            log.warning("comparison figure not written: %s", error)
        parent_id = self._parent_id()
        if parent_id is not None:
            mlflow_client = tr.client(tracking["uri"])
            written = [out / n for n in ("report.txt", "report.json", "comparison.png")]
            for path in written:
                if path.is_file():
                    mlflow_client.log_artifact(parent_id, str(path))
            link_to_artifacts(mlflow_client.get_run(parent_id).info.artifact_uri, written)
            summary, missing = summary_metrics(built)
            if self.started:
                summary["time/multirun_s"] = time.perf_counter() - self.started
            from mlflow.entities import Metric, RunTag

            now = int(time.time() * 1000)
            mlflow_client.log_batch(
                parent_id,
                metrics=[Metric(k, v, now, 0) for k, v in summary.items()],
                tags=[RunTag(tr.MISSING_TAG_PREFIX + k, why) for k, why in missing.items()],
            )
        log.info("report: %d runs (%.1f s)", len(records), time.perf_counter() - began)
        where = f"{out}/report.txt"
        found = tr.client(tracking["uri"]).get_experiment_by_name(tracking["experiment"])
        experiment_id = found.experiment_id if found is not None else "0"
        print(f"(report written to {where}; MLflow: {tracking['uri']}; runs in the UI: "
              f"{tr.ui_url(tracking['uri'], experiment_id)})", flush=True)  # fmt: skip


def prepare_report(uri: str, experiment: str) -> None:
    """While the jobs run, in a thread of the launcher: the imports and the MLflow store the
    report needs (mlflow, scipy.stats, matplotlib: 3-5 s of CPU), so that the report after the
    last job does not wait for them. Not at a lower priority: the report would then wait on
    the import lock of a thread starved by the jobs. Best effort: the report does all it needs."""
    try:
        from scipy import stats  # noqa: F401 - imported for the report

        from macrolab.experiment import tracking as tr
        from macrolab.plotting import pyplot

        tr.client(uri).get_experiment_by_name(experiment)  # the store's engine, opened
        pyplot()
    except Exception as error:  # noqa: BLE001 - the report itself will say what is wrong
        log.debug("report not prepared ahead: %s", error)


def link_to_artifacts(artifact_uri: str, files: list[Path]) -> None:
    """Stored once: each file, now in a local artifact store, becomes a link to its copy there
    (a remote store keeps the files where they are: they are small)."""
    from urllib.parse import unquote, urlparse

    if not artifact_uri.startswith("file:"):
        return
    root = Path(unquote(urlparse(artifact_uri).path))
    for path in files:
        stored = root / path.name
        if path.is_file() and not path.is_symlink() and stored.is_file():
            path.unlink()
            path.symlink_to(stored)


def summary_metrics(built: Any) -> tuple[dict[str, float], dict[str, str]]:
    """The parent run's metrics: per group (``pbd``, ``pbd_k10`` ...) its runs, completion rate,
    section time mean and 95% interval, lateral deviation; and the comparison, if any. A value
    that would be NaN is left out, with the reason (second mapping)."""
    import math
    import re

    metrics: dict[str, float] = {}
    missing: dict[str, str] = {}

    def put(key: str, value: float, why: str) -> None:
        if value is not None and math.isfinite(value):
            metrics[key] = float(value)
        else:
            missing[key] = why

    for group in built.groups:
        name = re.sub(r"[^A-Za-z0-9_.\-]+", "_", group.group).strip("_") or "all"
        times = group.section_time_s
        put(f"{name}/runs", float(group.runs), "")
        put(f"{name}/completion_rate", group.completion_rate, "no run has eval/completed")
        put(f"{name}/section_time_s_mean", times.mean, "no run of the group finished")
        put(f"{name}/section_time_s_ci_low", times.low, "fewer than 2 finished runs")
        put(f"{name}/section_time_s_ci_high", times.high, "fewer than 2 finished runs")
        put(f"{name}/lateral_dev_m_mean", group.lateral_dev_m.mean, "no run measured it")
    comparison = built.comparison
    if comparison is not None:
        put("comparison/improvement_pct", comparison.improvement_pct, "")
        put("comparison/welch_p", comparison.welch_p, "the times do not vary")
        put("comparison/mannwhitney_p", comparison.mannwhitney_p, "the times do not vary")
    return metrics, missing
