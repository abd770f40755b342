"""Hydra callback: prepare the tracking store before jobs start, print the report when they end.

Configured in ``conf/config.yaml`` under ``hydra.callbacks.macrolab_tracking``. It runs in the
launching process (for joblib, submitit and ray alike):

* ``on_multirun_start``: creates the SQLite database once (a copy of a migrated template, see
  :func:`macrolab.experiment.tracking.create_sqlite_store`), before any parallel job can race
  on a fresh database, without importing mlflow (the jobs create the experiment under a file
  lock); caps numba's threads per job so that joblib
  workers x numba threads do not oversubscribe the cores (``NUMBA_NUM_THREADS``, inherited by
  the workers the launcher starts afterwards).
* ``on_multirun_end``: reads this multirun's runs back from MLflow (tag ``multirun`` = the sweep
  folder) and prints the ``macrolab-report`` table; writes ``report.txt``, ``report.json`` and
  ``comparison.png`` into the sweep folder.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def _resolved(config: DictConfig, key: str) -> Any:
    """A node of the launching process's config, interpolations (``${hydra:...}``) resolved."""
    if not HydraConfig.initialized():
        HydraConfig.instance().set_config(config)
    node = OmegaConf.select(config, key, throw_on_missing=False)
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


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
        from macrolab.experiment.tracking import prepare_database

        tracking = _resolved(config, "tracking")
        if not tracking or not tracking.get("enabled", True):
            return
        if not tracking.get("experiment"):
            raise ConfigError("tracking.experiment must be a non-empty name")
        prepare_database(tracking["uri"])

    # -- after -----------------------------------------------------------------------------
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        tracking = _resolved(config, "tracking")
        if not self.report or not tracking or not tracking.get("enabled", True):
            return
        from macrolab.experiment import report as reporting
        from macrolab.files import atomic_save_figure

        sweep_dir = str(_resolved(config, "hydra.sweep.dir"))
        records = reporting.load_runs(tracking["uri"], tracking["experiment"], multirun=sweep_dir)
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
        try:
            curves = reporting.load_curves(tracking["uri"], records, group_by=self.group_by)
            figure = reporting.comparison_figure(built, curves)
            atomic_save_figure(out / "comparison.png", figure, dpi=120)
        except Exception as error:  # a figure must not hide the table
            log.warning("comparison figure not written: %s", error)
        print(f"(report written to {out}/report.txt; MLflow: {tracking['uri']})", flush=True)
