"""MLflow tracking with macrolab's conventions: one run per job, one experiment per experiment config.

Embedded by default: an SQLite database under ``outputs/`` at an absolute path, shared by every
job of a multirun. A fresh SQLite database raced by parallel first users fails (both try to
create the schema), so :func:`prepare_store` creates it, and the experiment, once, under an
exclusive file lock; the Hydra callback (:mod:`macrolab.experiment.callbacks`) calls it in the
launching process before any job starts, and every job calls it again (a no-op once the schema
exists). ``tracking.uri=http://host:5000`` points every job at an MLflow server instead.

Everything goes through an explicit :class:`mlflow.MlflowClient` and a run id, never MLflow's
process-global "active run": joblib reuses worker processes, and a global run would leak from one
job into the next.

Conventions (see ``docs/experiment.md``):
    runs: a multirun is one parent run (``macrolab.run_kind=multirun``, named after its sweep
        folder, holding the report) with one child run per job (``mlflow.parentRunId``,
        ``macrolab.run_kind=job``), named by its swept values (``macros=pbd,seed=3``); a single
        job (``hydra.mode=RUN``) goes into the experiment ``<experiment>-single``, so a report
        or a chart of the experiment never mixes it in
    tags: ``arm``, ``seed``, ``selector``, ``distance``, ``learner``, ``simulator``,
        ``multirun`` (the sweep folder), ``mlflow.source.git.commit``, ``macrolab.version``;
        ``missing/<metric>``: why a metric is not logged (MLflow hides NaN, so none is logged)
    params: the flattened composed config (``simulator.section.start_m`` ...), batched
    metrics: ``train/section_time_s``, ``train/return``, ``train/off_track``: the curves at a
        resolution MLflow's charts draw, one point per window of episodes (about
        :data:`CURVE_POINTS` a run; the mean over the window, step = its last episode, counted
        from 1; every episode when there are fewer); ``eval/section_time_s``,
        ``eval/completed``, ``eval/lateral_dev_m``, ``eval/zigzag``, ``eval/objective_s``;
        ``demo/section_time_s``, the demonstrator's own time on the section; ``system/*``
        (MLflow's system metrics, when psutil is installed)
    inputs: the demonstration, as a dataset with its digest and source
    artifacts: ``config.yaml`` (resolved), ``hydra/overrides.yaml``, ``macros/macro_library.json``,
        ``policy/`` (the greedy policy as an MLflow pyfunc model), ``figures/``, and the full
        per-episode curves, ``training/curves.npz`` (and ``.csv``), which the report and the
        notebook read
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import re
import shutil
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np

from macrolab.errors import ConfigError
from macrolab.files import file_digest, file_lock, process_alive

#: Metric names, in one place so the report, the notebook and the pipeline agree.
TRAIN_SECTION_TIME = "train/section_time_s"
TRAIN_RETURN = "train/return"
TRAIN_OFF_TRACK = "train/off_track"
EVAL_SECTION_TIME = "eval/section_time_s"
EVAL_COMPLETED = "eval/completed"
EVAL_LATERAL_DEV = "eval/lateral_dev_m"
EVAL_ZIGZAG = "eval/zigzag"
DEMO_SECTION_TIME = "demo/section_time_s"
#: Seconds a job spent in MLflow (store, run, params, metrics, artifacts; not its import).
MLFLOW_SECONDS = "time/mlflow_s"

#: The full per-episode curves of a run (every episode), as an artifact.
CURVES_ARTIFACT = "training/curves.npz"
#: About how many points a logged training curve has: MLflow's charts draw a few hundred
#: points (they sample longer histories), and logging all 8,000 episodes of three curves took
#: 4 s of a job's 46 s; the full curves are the artifact above.
CURVE_POINTS = 200

MULTIRUN_TAG = "multirun"
#: What a run is: ``multirun`` (a sweep's parent), ``job`` (a sweep's child), ``single`` (one
#: ``hydra.mode=RUN`` job), ``train`` / ``generate`` (those apps, when tracked).
RUN_KIND_TAG = "macrolab.run_kind"
PARENT_RUN_TAG = "mlflow.parentRunId"  # MLflow's own: the UI nests a child under its parent
#: On a parent run: the config keys the sweep varies (comma-separated), for the children's names.
SWEPT_KEYS_TAG = "macrolab.swept_keys"
#: ``missing/<metric>`` = why that metric was left out (it would have been NaN).
MISSING_TAG_PREFIX = "missing/"
GIT_COMMIT_TAG = "mlflow.source.git.commit"  # MLflow's own: the UI shows it on the run page
VERSION_TAG = "macrolab.version"
#: A single job's runs go into ``<experiment>`` + this, never among a multirun's runs.
SINGLE_JOB_SUFFIX = "-single"

_MAX_PARAMS_PER_BATCH = 100
_MAX_METRICS_PER_BATCH = 1000
_MAX_PARAM_VALUE = 6000
_MAX_KEY = 250


def sqlite_path(uri: str) -> Path | None:
    """The database file of an ``sqlite:///`` URI, or None for any other store."""
    if not uri.startswith("sqlite:"):
        return None
    parsed = urlparse(uri)
    path = parsed.path
    if uri.startswith("sqlite:////"):  # absolute: sqlite:////abs/path.db
        path = "/" + path.lstrip("/")
    return Path(path)


def sqlite_uri(db_path: str | os.PathLike[str]) -> str:
    """``sqlite:////abs/path.db`` for a database file (made absolute)."""
    return "sqlite:///" + str(Path(db_path).expanduser().resolve())


def default_artifact_location(uri: str, artifact_root: str | None) -> str | None:
    """Where an experiment's artifacts go: ``artifact_root`` if set, else beside the database."""
    if artifact_root:
        return Path(artifact_root).expanduser().resolve().as_uri()
    db = sqlite_path(uri)
    if db is not None:
        return (db.parent / "mlartifacts").resolve().as_uri()
    return None  # a server decides (mlflow server --artifacts-destination)


@contextlib.contextmanager
def _store_lock(uri: str) -> Iterator[None]:
    """An exclusive lock beside an SQLite database (nothing for servers)."""
    db = sqlite_path(uri)
    if db is None:
        yield
        return
    with file_lock(db.with_name(db.name + ".lock")):
        yield


def store_template_dir() -> Path:
    """Where the migrated empty MLflow database is kept, once per machine and MLflow version.

    ``MACROLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/macrolab`` (``~/.cache/macrolab``).
    """
    base = os.environ.get("MACROLAB_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "macrolab"
    )
    return Path(base)


def _migrate_empty_store(db: Path) -> None:
    """Create MLflow's tables in a new SQLite file (all migrations; no experiment yet)."""
    import sqlalchemy
    from mlflow.store.db.utils import _initialize_tables

    engine = sqlalchemy.create_engine(sqlite_uri(db))
    try:
        _initialize_tables(engine)
    finally:
        engine.dispose()


def _store_template() -> Path | None:
    """The migrated empty database of this MLflow version (made once), or None if it cannot be
    kept (a read-only cache folder): then each new store is migrated in place."""
    from importlib.metadata import version

    folder = store_template_dir()
    template = folder / f"mlflow-{version('mlflow')}-empty.db"
    if template.is_file():
        return template
    try:
        with file_lock(folder / (template.name + ".lock")):
            if not template.is_file():
                partial = template.with_name(f".{template.name}.{os.getpid()}.partial")
                try:
                    _migrate_empty_store(partial)
                    os.replace(partial, template)
                finally:
                    partial.unlink(missing_ok=True)
    except OSError:
        return None
    return template


def _empty_store_file(path: Path) -> None:
    """Write a migrated, empty MLflow database at ``path`` (a new file).

    A fresh database costs seconds of MLflow's schema migrations, so they run once per machine
    (:func:`store_template_dir`) and every new store is a copy of that template; MLflow adds its
    Default experiment when it first opens the copy, as it does in a store it creates itself.
    """
    template = _store_template()
    if template is not None:
        shutil.copyfile(template, path)
    else:
        _migrate_empty_store(path)


#: the URI schemes of the tracking stores MLflow supports (``postgresql+psycopg2`` counts as
#: ``postgresql``); a bare path would be MLflow's deprecated file store
TRACKING_SCHEMES = ("sqlite", "http", "https", "postgresql", "mysql", "mssql", "databricks", "file")
_ANSWERING_SERVERS: set[str] = set()


def check_server_answers(uri: str, *, timeout_s: float = 5.0) -> None:
    """For an ``http(s)://`` tracking URI, one quick request, so a server that is down is one
    line now rather than minutes of MLflow's retries and a traceback."""
    import urllib.error
    import urllib.request

    if not uri.startswith(("http://", "https://")) or uri in _ANSWERING_SERVERS:
        return
    try:
        parsed = urlparse(uri)  # urllib takes no user:password@: MLflow sends it as a header
        bare = parsed._replace(netloc=parsed.netloc.rpartition("@")[2]).geturl()
        urllib.request.urlopen(bare.rstrip("/") + "/health", timeout=timeout_s).close()
    except urllib.error.HTTPError:
        pass  # it answered (perhaps asking for credentials, which MLflow sends)
    except (urllib.error.URLError, OSError) as error:
        reason = getattr(error, "reason", error)
        raise ConfigError(
            f"tracking.uri {mask_uri(uri)}: no MLflow server answers ({reason}); start one "
            "(mlflow server ..., docs/experiment.md) or use the embedded tracking=sqlite"
        ) from None
    _ANSWERING_SERVERS.add(uri)


def mask_uri(uri: str) -> str:
    """``uri`` with the password of ``user:password@`` shown as ``***`` (for messages, logs)."""
    from macrolab.errors import mask_passwords

    return mask_passwords(uri)


def check_store(uri: str) -> None:
    """The cheap checks of a tracking URI, before any work (no MLflow import, once per URI):
    a known scheme, a server that answers, an SQLite store that is whole if it is there."""
    if uri in _CHECKED_STORES:
        return
    check_uri(uri)
    db = sqlite_path(uri)
    if db is not None and db.exists():
        _refuse_damaged_store(db)
    _CHECKED_STORES.add(uri)


def _refuse_damaged_store(db: Path) -> None:
    """One line saying how to move a damaged or half-migrated SQLite store aside."""
    from macrolab.errors import MacrolabError

    problem = sqlite_store_problem(db)
    if problem is not None:
        raise MacrolabError(
            f"tracking store {db} {problem}; move it aside (mv {db} {db}.damaged) and run "
            "again for a new store, or point tracking.uri at another one"
        )


_CHECKED_STORES: set[str] = set()


def client(uri: str) -> Any:
    """An MlflowClient for ``uri`` (imported lazily: mlflow is slow to import)."""
    from mlflow import MlflowClient

    check_uri(uri)
    # MLflow's download bars write carriage returns into logs (the report reads artifacts)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    return MlflowClient(tracking_uri=uri)


def check_uri(uri: str) -> None:
    """A one-line ConfigError for a tracking URI MLflow cannot use or a server that is down."""
    scheme = urlparse(uri).scheme.split("+")[0]
    if scheme not in TRACKING_SCHEMES:
        raise ConfigError(
            f"tracking.uri {mask_uri(uri)!r}: expected sqlite:////abs/path.db, an http(s):// "
            f"MLflow server or a database URL ({', '.join(TRACKING_SCHEMES)})"
        )
    check_server_answers(uri)


def prepare_database(uri: str) -> None:
    """Before a multirun: the SQLite database made (a copy of the template, under the lock), or
    the server checked. Cheap, and without importing mlflow once the template exists; each job
    then finds or creates the experiment (:func:`prepare_store`, under the same lock)."""
    check_uri(uri)
    if sqlite_path(uri) is not None:
        with _store_lock(uri):
            create_sqlite_store(uri)


def sqlite_store_problem(db: Path) -> str | None:
    """What is wrong with an existing SQLite tracking store, or None if it looks whole.

    Not an SQLite file, damaged pages (``PRAGMA quick_check``), no MLflow schema, or a
    migration that stopped half-way (alembic's ``_alembic_tmp_*`` tables left behind, as a full
    disk leaves them) each give one sentence; cheap (milliseconds for a store of many runs).
    """
    import sqlite3

    try:
        opened = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=60)
        with contextlib.closing(opened) as connection:
            (check,) = connection.execute("PRAGMA quick_check").fetchone()
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
    except sqlite3.DatabaseError as error:
        if "locked" in str(error) or "busy" in str(error):
            return None  # another job writes to it: in use, so not damaged
        return f"is not a readable SQLite database ({error})"
    if check != "ok":
        return f"is damaged (SQLite: {' '.join(str(check).split())[:120]})"
    half = sorted(name for name in tables if name.startswith("_alembic_tmp_"))
    if half:
        return f"was left half-migrated (table {half[0]} from an interrupted schema upgrade)"
    if tables and "alembic_version" not in tables:
        return "is an SQLite database but not an MLflow tracking store"
    return None


def create_sqlite_store(uri: str) -> None:
    """Make sure an ``sqlite:`` tracking store is whole: create it atomically, or check it.

    A missing database is created in a temporary file beside it (a copy of the migrated
    template, :func:`_empty_store_file`), then moved into place with ``os.replace``: so on a full disk (or a kill) the store is
    either whole or absent, never half-migrated. An existing one is checked
    (:func:`sqlite_store_problem`), and a damaged one stops with one line saying what to do.
    Call it under :func:`_store_lock`. Servers and other databases: nothing to do.
    """
    from macrolab.errors import MacrolabError

    db = sqlite_path(uri)
    if db is None:
        return
    if db.is_file() and db.stat().st_size == 0:
        db.unlink()  # an empty file (``touch``): made whole below, not migrated in place
    if db.exists():
        if uri in _CHECKED_STORES:  # checked once per process (quick_check reads every page)
            return
        _refuse_damaged_store(db)
        _CHECKED_STORES.add(uri)
        return
    from macrolab.files import DISK_FULL_ERRNOS, sweep_stale_temp_files, writer_tag

    db.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_temp_files(db.parent, db.name)
    temp = db.with_name(f".{db.name}.{writer_tag()}.migrating.tmp")  # files.py's pattern
    try:
        _empty_store_file(temp)
        os.replace(temp, db)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        if isinstance(error, Exception) and not isinstance(error, OSError):
            reason = " ".join(str(getattr(error, "orig", None) or error).split())[:200]
            if "full" in reason or "disk" in reason:
                raise OSError(28, "No space left on device", str(db)) from None
            raise MacrolabError(f"cannot create the tracking store {db}: {reason}") from None
        if isinstance(error, OSError) and error.errno in DISK_FULL_ERRNOS:
            # named after the store (copyfile names the template it read, or nothing)
            raise OSError(error.errno, error.strerror, str(db)) from None
        raise


def single_job_experiment(experiment: str) -> str:
    """The experiment a single job (``hydra.mode=RUN``) of ``experiment`` is recorded in."""
    return experiment + SINGLE_JOB_SUFFIX


def prepare_store(uri: str, experiment: str, *, artifact_root: str | None = None) -> str:
    """Create the tracking database (if SQLite) and the experiment once; return its id.

    Safe to call from many processes at once: the schema creation and the experiment creation
    run under an exclusive file lock for SQLite, and a server's "already exists" is absorbed.
    """
    if not experiment:
        raise ConfigError("tracking.experiment must be a non-empty name")
    from mlflow.exceptions import MlflowException

    with _store_lock(uri):
        create_sqlite_store(uri)
        mlflow_client = client(uri)
        found = mlflow_client.get_experiment_by_name(experiment)
        if found is not None:
            if found.lifecycle_stage == "deleted":
                mlflow_client.restore_experiment(found.experiment_id)
            fail_stale_runs(mlflow_client, found.experiment_id)
            return found.experiment_id
        try:
            # the kind tells MLflow 3's UI to open the experiment on its runs (a new experiment
            # without it may open on the GenAI onboarding page)
            return mlflow_client.create_experiment(
                experiment,
                artifact_location=default_artifact_location(uri, artifact_root),
                tags={"mlflow.experimentKind": "custom_model_development"},
            )
        except MlflowException:
            found = mlflow_client.get_experiment_by_name(experiment)
            if found is None:
                raise
            return found.experiment_id


#: tags naming the process that owns a run, so a run left RUNNING by a killed process is found
HOST_TAG, PID_TAG = "macrolab.host", "macrolab.pid"


def fail_stale_runs(mlflow_client: Any, experiment_id: str) -> list[str]:
    """Mark FAILED the RUNNING runs of this machine whose process is gone (a killed sweep).

    Only runs tagged with this host and a process id that no longer runs: a run of a live job,
    or of another machine sharing a server, is never touched. Returns the run ids marked.
    """
    import socket

    host = socket.gethostname()
    stale = []
    for run in mlflow_client.search_runs(
        [experiment_id], filter_string="attributes.status = 'RUNNING'", max_results=1000
    ):
        tags = run.data.tags
        pid = tags.get(PID_TAG, "")
        if tags.get(HOST_TAG) != host or not pid.isdigit() or process_alive(int(pid)):
            continue
        mlflow_client.set_terminated(run.info.run_id, status="FAILED")
        stale.append(run.info.run_id)
    return stale


def flatten(config: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """A nested config as ``{"a.b.c": "value"}`` strings, lists kept whole (``[1, 2]``)."""
    flat: dict[str, str] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, prefix=f"{name}."))
        else:
            flat[name] = str(value)
    return flat


@functools.cache
def provenance_tags() -> dict[str, str]:
    """``macrolab.version`` and, from a git checkout of macrolab, ``mlflow.source.git.commit``
    (plus ``macrolab.git_dirty=true`` when the checkout has uncommitted changes)."""
    import macrolab

    tags = {VERSION_TAG: str(macrolab.__version__)}
    source = Path(macrolab.__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(source), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no", "."],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return tags  # an installed package, or no git: the version alone
    if re.fullmatch(r"[0-9a-f]{40}", commit):
        tags[GIT_COMMIT_TAG] = commit
        if dirty:
            tags["macrolab.git_dirty"] = "true"
    return tags


def start_system_metrics(uri: str, run_id: str, *, interval_s: float = 10.0) -> Any:
    """MLflow's system-metrics sampler (``system/cpu_utilization_percentage`` ...) for a run,
    every ``interval_s`` s on a daemon thread; None without psutil or when
    ``MLFLOW_ENABLE_SYSTEM_METRICS_LOGGING=false``."""
    if os.environ.get("MLFLOW_ENABLE_SYSTEM_METRICS_LOGGING", "").lower() in ("false", "0"):
        return None
    try:
        import psutil  # noqa: F401  MLflow's sampler needs it
        from mlflow.system_metrics.system_metrics_monitor import SystemMetricsMonitor
    except ImportError:
        return None
    import logging

    logging.getLogger("mlflow.system_metrics").setLevel(logging.WARNING)  # no start/stop lines
    monitor = SystemMetricsMonitor(run_id, sampling_interval=interval_s, tracking_uri=uri)
    monitor.start()
    return monitor


def ui_url(uri: str, experiment_id: str, *, host: str = "http://127.0.0.1:5000") -> str:
    """The MLflow UI page with an experiment's runs (for a server: on that server).

    ``#/experiments/<id>/runs`` opens the runs table of MLflow 3.x's experiment page directly,
    with a multirun's jobs nested under their parent run.
    """
    base = uri.rstrip("/") if uri.startswith(("http://", "https://")) else host
    return f"{base}/#/experiments/{experiment_id}/runs"


def _param_value(value: str) -> str:
    if len(value) <= _MAX_PARAM_VALUE:
        return value
    return value[: _MAX_PARAM_VALUE - 12] + "...(cut)"


class JobTracker:
    """One MLflow run for one job: tags, params, buffered metrics, artifacts.

    Params, tags and metrics are buffered and sent with ``log_batch`` (up to 1,000 entries a
    request) when the run ends.
    Use as a context manager: the run ends FINISHED, or FAILED (and KILLED on Ctrl-C) with the
    buffer flushed either way. ``seconds`` is the time spent in MLflow so far (its import not
    counted); the run logs it as ``time/mlflow_s`` when it ends (all but that last flush).
    """

    def __init__(
        self,
        uri: str,
        experiment: str,
        *,
        run_name: str | None = None,
        tags: Mapping[str, Any] | None = None,
        artifact_root: str | None = None,
        flush_every: int = 5000,
        parent_run_id: str | None = None,
        system_metrics: bool = True,
    ) -> None:
        import mlflow.entities  # noqa: F401 - imports are not MLflow's time per job

        if sqlite_path(uri) is not None:
            import mlflow.store.tracking.sqlalchemy_store  # noqa: F401

        self.seconds = 0.0
        self.uri = uri
        self._metrics: list[Any] = []
        self._missing: dict[str, str] = {}  # metric -> why it was left out
        self._missing_sent: set[str] = set()
        self._params: list[Any] = []
        self._tags: list[Any] = []
        self._flush_every = flush_every
        self._ended = False
        self._monitor: Any = None
        with self._timed():
            self.experiment_id = prepare_store(uri, experiment, artifact_root=artifact_root)
            self.client = client(uri)
            clean_tags = {**provenance_tags()}
            clean_tags.update({k: str(v) for k, v in (tags or {}).items() if v is not None})
            if parent_run_id:
                clean_tags[PARENT_RUN_TAG] = parent_run_id
            import socket

            clean_tags.update({HOST_TAG: socket.gethostname(), PID_TAG: str(os.getpid())})
            run = self.client.create_run(self.experiment_id, run_name=run_name, tags=clean_tags)
        self.run_id: str = run.info.run_id
        self.artifact_uri: str = run.info.artifact_uri
        if system_metrics:
            self._monitor = start_system_metrics(uri, self.run_id)

    @contextlib.contextmanager
    def _timed(self) -> Iterator[None]:
        began = time.perf_counter()
        try:
            yield
        finally:
            self.seconds += time.perf_counter() - began

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> JobTracker:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any
    ) -> None:
        from macrolab.execution.settings import TrainingInterrupted

        if exc_type is None:
            status = "FINISHED"
        elif issubclass(exc_type, KeyboardInterrupt | TrainingInterrupted):
            status = "KILLED"  # Ctrl-C (training saved a checkpoint first)
        else:
            status = "FAILED"
        self.end(status)

    def end(self, status: str = "FINISHED") -> None:
        """Flush the metric buffer and close the run."""
        if self._ended:
            return
        self._ended = True
        try:
            if self._monitor is not None:
                with contextlib.suppress(Exception):  # a sampler must not fail the run
                    self._monitor.finish()
            self.log_metric(MLFLOW_SECONDS, self.seconds)
            self.flush()
        finally:
            self.client.set_terminated(self.run_id, status=status)

    # -- logging ---------------------------------------------------------------------------
    def set_tags(self, tags: Mapping[str, Any]) -> None:
        """Set (or overwrite) run tags (buffered: sent with the metrics)."""
        from mlflow.entities import RunTag

        self._tags.extend(RunTag(key[:_MAX_KEY], str(value)) for key, value in tags.items())

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Log params (nested mappings are flattened; values cut to 6,000 chars), buffered: sent
        with the metrics, in as few requests as MLflow's batch limits allow."""
        from mlflow.entities import Param

        flat = flatten(params)
        self._params.extend(
            Param(key[:_MAX_KEY], _param_value(value)) for key, value in sorted(flat.items())
        )

    def log_metric(
        self, key: str, value: float | None, step: int = 0, *, missing: str | None = None
    ) -> None:
        """Buffer one metric value (sent at ``flush_every`` values or at the end).

        A value that is None, NaN or infinite is left out (MLflow's UI hides NaN, so a run
        would show fewer metrics than it has), and the tag ``missing/<key>`` says why:
        ``missing``, or a generic reason.
        """
        from mlflow.entities import Metric

        if value is None or not math.isfinite(float(value)):
            if key not in self._missing:
                self._missing[key] = missing or "not measured (the value would be NaN)"
            return
        self._metrics.append(Metric(key, float(value), int(time.time() * 1000), int(step)))
        if len(self._metrics) >= self._flush_every:
            self.flush()

    def log_metrics(
        self,
        metrics: Mapping[str, float | None],
        step: int = 0,
        *,
        missing: Mapping[str, str] | None = None,
    ) -> None:
        """Buffer several metrics at one step (``missing``: why a key may have no value)."""
        for key, value in metrics.items():
            self.log_metric(key, value, step, missing=(missing or {}).get(key))

    def log_series(self, key: str, values: Any, *, first_step: int = 0) -> None:
        """Buffer a whole curve, one value per step (e.g. per episode)."""
        for offset, value in enumerate(values):
            self.log_metric(key, float(value), first_step + offset)

    def log_curve(self, key: str, values: Any, *, points: int = CURVE_POINTS) -> int:
        """Buffer a per-episode curve at about ``points`` points (see :func:`curve_points`);
        return how many. The full curve belongs in an artifact (:data:`CURVES_ARTIFACT`)."""
        steps, means = curve_points(values, points=points)
        now = int(time.time() * 1000)
        from mlflow.entities import Metric

        self._metrics.extend(
            Metric(key, float(v), now, int(s)) for s, v in zip(steps, means, strict=True)
        )
        if len(self._metrics) >= self._flush_every:
            self.flush()
        return len(steps)

    def flush(self) -> None:
        """Send what is buffered, with the ``missing/`` tags of metrics left out: each request
        up to 100 params, 100 tags and 1,000 entries in all (MLflow's limits), so a job's whole
        run is two or three requests (one SQLite transaction each)."""
        unsent = {k: reason for k, reason in self._missing.items() if k not in self._missing_sent}
        if unsent:
            self._missing_sent.update(unsent)
            self.set_tags({MISSING_TAG_PREFIX + key: reason for key, reason in unsent.items()})
        params, self._params = self._params, []
        tags, self._tags = self._tags, []
        metrics, self._metrics = self._metrics, []
        with self._timed():
            while params or tags or metrics:
                p, params = params[:_MAX_PARAMS_PER_BATCH], params[_MAX_PARAMS_PER_BATCH:]
                t, tags = tags[:_MAX_PARAMS_PER_BATCH], tags[_MAX_PARAMS_PER_BATCH:]
                room = _MAX_METRICS_PER_BATCH - len(p) - len(t)
                m, metrics = metrics[:room], metrics[room:]
                self.client.log_batch(self.run_id, metrics=m, params=p, tags=t)

    def log_artifact(self, path: str | os.PathLike[str], artifact_path: str | None = None) -> None:
        """Copy a file (or a whole folder) into the run's artifacts."""
        path = Path(path)
        with self._timed():
            if path.is_dir():
                self.client.log_artifacts(self.run_id, str(path), artifact_path)
            else:
                self.client.log_artifact(self.run_id, str(path), artifact_path)

    def log_text(self, text: str, artifact_file: str) -> None:
        """Write text as an artifact file."""
        with self._timed():
            self.client.log_text(self.run_id, text, artifact_file)

    def log_dataset(
        self,
        path: str | os.PathLike[str],
        *,
        name: str,
        context: str = "training",
        digest: str | None = None,
    ) -> None:
        """Record a data file this run read as an MLflow dataset input (``mlflow.log_input``).

        Only its metadata is logged: the source (the file's path), a digest (the file's
        SHA-256, first 16 hex digits, unless given) and the name; the file is not copied.
        """
        import warnings

        from mlflow.data.dataset_source_registry import resolve_dataset_source
        from mlflow.data.meta_dataset import MetaDataset
        from mlflow.entities import DatasetInput, InputTag

        path = Path(path).resolve()
        with warnings.catch_warnings():  # "can be interpreted in multiple ways": both are local
            warnings.simplefilter("ignore", UserWarning)
            source = resolve_dataset_source(str(path))
        dataset = MetaDataset(source, name=name, digest=digest or file_digest(path))
        entry = DatasetInput(
            dataset._to_mlflow_entity(), [InputTag("mlflow.data.context", context)]
        )
        # parallel jobs log the same dataset: the store's check-then-insert races on SQLite
        with _store_lock(self.uri):
            self.client.log_inputs(self.run_id, [entry])


def curve_points(values: Any, *, points: int = CURVE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of a per-episode curve at about ``points`` points.

    Episodes are taken in windows of ``ceil(n / points)`` (1: every episode); a point is the
    mean of the window's finite values (NaN = not measured in that episode, such as the section
    time of an episode that did not finish), at step = the window's last episode counted from
    1. A window without a finite value gives no point, so no NaN is logged.
    """
    data = np.asarray(values, dtype=np.float64).ravel()
    n = len(data)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    window = max(1, math.ceil(n / max(1, int(points))))
    starts = np.arange(0, n, window)
    finite = np.isfinite(data)
    sums = np.add.reduceat(np.where(finite, data, 0.0), starts)
    counts = np.add.reduceat(finite.astype(np.int64), starts)
    steps = np.minimum(starts + window, n)
    kept = counts > 0
    return steps[kept].astype(np.int64), sums[kept] / counts[kept]


def run_tags(cfg: Mapping[str, Any], *, multirun: str | None = None) -> dict[str, str]:
    """The conventional tags from a composed config (plain containers)."""

    def name_of(node: Any) -> str | None:
        return node.get("name") if isinstance(node, Mapping) else None

    tags = {
        "arm": cfg.get("arm"),
        "seed": cfg.get("seed"),
        "selector": name_of(cfg.get("selector")),
        "distance": name_of(cfg.get("distance")),
        "learner": name_of(cfg.get("learner")),
        "simulator": name_of(cfg.get("simulator")),
    }
    if multirun:
        tags[MULTIRUN_TAG] = multirun
    return {key: str(value) for key, value in tags.items() if value is not None}


def swept_keys(
    overrides: Sequence[str], sweeper_params: Mapping[str, Any] | None = None
) -> list[str]:
    """The config keys a sweep varies: swept in ``hydra.sweeper.params`` or on the command line
    (the command line wins), with more than one value; ``hydra.*`` keys never count."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    items = [f"{key}={value}" for key, value in (sweeper_params or {}).items()] + list(overrides)
    swept: dict[str, bool] = {}
    for override in OverridesParser.create().parse_overrides(items):
        if override.is_hydra_override():
            continue
        key = override.get_key_element() if override.package else override.key_or_group
        if not override.is_sweep_override():
            swept[key] = False
        elif override.is_discrete_sweep():
            swept[key] = len(list(override.sweep_string_iterator())) > 1
        else:
            swept[key] = True  # an interval (Optuna, ...)
    return [key for key, varies in swept.items() if varies]


def run_name(job_overrides: Sequence[str], keys: Sequence[str] | None, fallback: str) -> str:
    """A job's run name in Hydra's ``override_dirname`` style: ``macros=pbd,seed=3``.

    Only the overrides of ``keys`` (the swept ones; None: all but ``hydra.*``), sorted by key as
    Hydra sorts them; ``fallback`` when none is left.
    """
    chosen = []
    for text in job_overrides:
        key = text.split("=", 1)[0].lstrip("+~")
        if key.startswith("hydra.") or (keys is not None and key not in keys):
            continue
        chosen.append(text.lstrip("+~"))
    return ",".join(sorted(chosen, key=lambda t: t.split("=", 1)[0])) or fallback


def _quoted(value: str) -> str:
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


#: In a sweep folder: what the launching process knows of the sweep (written before any job).
SWEEP_FILE = ".macrolab-sweep.json"


def write_sweep(
    sweep_dir: str, *, swept: Sequence[str], overrides: Sequence[str], description: str | None
) -> None:
    """Before a multirun's jobs: its swept keys and command line, for the jobs' run names and
    the parent run the first job opens (:func:`parent_for_job`). No mlflow import here."""
    import json

    from macrolab.files import atomic_write_text

    folder = Path(sweep_dir)
    folder.mkdir(parents=True, exist_ok=True)
    import socket

    sweep = {"swept": list(swept), "overrides": list(overrides), "description": description,
             "host": socket.gethostname(), "pid": os.getpid()}  # fmt: skip  # the launcher's
    atomic_write_text(folder / SWEEP_FILE, json.dumps(sweep, indent=2) + "\n")


def parent_for_job(
    uri: str, experiment: str, sweep_dir: str, *, artifact_root: str | None = None
) -> tuple[str, list[str]] | None:
    """(parent run id, swept keys) of the multirun a job belongs to: found, or opened by the
    first job to ask (under a lock in the sweep folder). None when the launching process wrote
    no sweep description (:func:`write_sweep`: no macrolab callback), so no parent is made."""
    import json

    path = Path(sweep_dir) / SWEEP_FILE
    if not path.is_file():
        return None
    sweep = json.loads(path.read_text())
    with file_lock(path.with_name(SWEEP_FILE + ".lock")):
        found = find_parent_run(uri, experiment, sweep_dir)
        if found is not None:
            return found
        launcher = {HOST_TAG: sweep.get("host"), PID_TAG: sweep.get("pid")}  # stale: FAILED
        run_id = start_parent_run(
            uri, experiment, sweep_dir=sweep_dir, swept=sweep["swept"],
            overrides=sweep["overrides"], artifact_root=artifact_root,
            description=sweep.get("description"),
            tags={k: str(v) for k, v in launcher.items() if v is not None},
        )  # fmt: skip
        return run_id, list(sweep["swept"])


def start_parent_run(
    uri: str,
    experiment: str,
    *,
    sweep_dir: str,
    swept: Sequence[str],
    overrides: Sequence[str],
    artifact_root: str | None = None,
    description: str | None = None,
    tags: Mapping[str, str] | None = None,
) -> str:
    """Open a multirun's parent run (RUNNING until :func:`end_parent_run`); return its id."""
    experiment_id = prepare_store(uri, experiment, artifact_root=artifact_root)
    mlflow_client = client(uri)
    tags = {
        **provenance_tags(),
        RUN_KIND_TAG: "multirun",
        MULTIRUN_TAG: sweep_dir,
        SWEPT_KEYS_TAG: ",".join(swept),
        "macrolab.overrides": " ".join(overrides)[:_MAX_PARAM_VALUE],
        **(tags or {}),
    }
    if description:
        tags["mlflow.note.content"] = description
    run = mlflow_client.create_run(
        experiment_id, run_name=f"multirun {Path(sweep_dir).name}", tags=tags
    )
    import yaml

    mlflow_client.log_text(run.info.run_id, yaml.safe_dump(list(overrides)), "hydra/overrides.yaml")
    return run.info.run_id


def find_parent_run(uri: str, experiment: str, sweep_dir: str) -> tuple[str, list[str]] | None:
    """(parent run id, swept keys) of the multirun writing to ``sweep_dir``, or None."""
    mlflow_client = client(uri)
    found = mlflow_client.get_experiment_by_name(experiment)
    if found is None:
        return None
    runs = mlflow_client.search_runs(
        [found.experiment_id],
        filter_string=(
            f"tags.{MULTIRUN_TAG} = {_quoted(sweep_dir)} and tags.`{RUN_KIND_TAG}` = 'multirun'"
        ),
        max_results=1,
        order_by=["attributes.start_time DESC"],
    )
    if not runs:
        return None
    keys = runs[0].data.tags.get(SWEPT_KEYS_TAG, "")
    return runs[0].info.run_id, [key for key in keys.split(",") if key]


def end_parent_run(uri: str, run_id: str, status: str = "FINISHED") -> None:
    """Close a parent run (FINISHED, FAILED or KILLED)."""
    client(uri).set_terminated(run_id, status=status)
