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
    tags: ``arm``, ``seed``, ``selector``, ``distance``, ``learner``, ``simulator`` (+ ``multirun``)
    params: the flattened composed config (``simulator.section.start_m`` ...), batched
    metrics: ``train/section_time_s``, ``train/return``, ``train/off_track``: the curves at a
        resolution MLflow's charts draw, one point per window of episodes (about
        :data:`CURVE_POINTS` a run; the mean over the window, step = its last episode, counted
        from 1; every episode when there are fewer); ``eval/section_time_s``,
        ``eval/completed``, ``eval/lateral_dev_m``, ``eval/zigzag``; ``demo/section_time_s``,
        the demonstrator's own time on the section
    artifacts: ``config.yaml``, ``macros/macro_library.json``, ``qtable/``, ``figures/``, and
        the full per-episode curves, ``training/curves.npz`` (and ``.csv``), which the report and
        the notebook read
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import shutil
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np

from macrolab.errors import ConfigError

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

#: The tags every run carries (values taken from the composed config).
RUN_TAGS = ("arm", "seed", "selector", "distance", "learner", "simulator")
MULTIRUN_TAG = "multirun"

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
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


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
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / (template.name + ".lock"), "a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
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
        from macrolab.errors import MacrolabError

        problem = sqlite_store_problem(db)
        if problem is not None:
            raise MacrolabError(
                f"tracking store {db} {problem}; move it aside (mv {db} {db}.damaged) and run "
                "again for a new store, or point tracking.uri at another one"
            )
    _CHECKED_STORES.add(uri)


_CHECKED_STORES: set[str] = set()


def client(uri: str) -> Any:
    """An MlflowClient for ``uri`` (imported lazily: mlflow is slow to import)."""
    from mlflow import MlflowClient

    check_uri(uri)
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
        problem = sqlite_store_problem(db)
        if problem is not None:
            raise MacrolabError(
                f"tracking store {db} {problem}; move it aside (mv {db} {db}.damaged) and run "
                "again for a new store, or point tracking.uri at another one"
            )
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
            return mlflow_client.create_experiment(
                experiment, artifact_location=default_artifact_location(uri, artifact_root)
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
        if tags.get(HOST_TAG) != host or not pid.isdigit() or _process_alive(int(pid)):
            continue
        mlflow_client.set_terminated(run.info.run_id, status="FAILED")
        stale.append(run.info.run_id)
    return stale


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
    ) -> None:
        import mlflow.entities  # noqa: F401 - imports are not MLflow's time per job

        if sqlite_path(uri) is not None:
            import mlflow.store.tracking.sqlalchemy_store  # noqa: F401

        self.seconds = 0.0
        self.uri = uri
        self._metrics: list[Any] = []
        self._params: list[Any] = []
        self._tags: list[Any] = []
        self._flush_every = flush_every
        self._ended = False
        with self._timed():
            self.experiment_id = prepare_store(uri, experiment, artifact_root=artifact_root)
            self.client = client(uri)
            clean_tags = {k: str(v) for k, v in (tags or {}).items() if v is not None}
            import socket

            clean_tags.update({HOST_TAG: socket.gethostname(), PID_TAG: str(os.getpid())})
            run = self.client.create_run(self.experiment_id, run_name=run_name, tags=clean_tags)
        self.run_id: str = run.info.run_id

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
        if exc_type is None:
            status = "FINISHED"
        elif issubclass(exc_type, KeyboardInterrupt) or exc_type.__name__ == "TrainingInterrupted":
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

    def log_metric(self, key: str, value: float, step: int = 0) -> None:
        """Buffer one metric value (sent at ``flush_every`` values or at the end)."""
        from mlflow.entities import Metric

        self._metrics.append(Metric(key, float(value), int(time.time() * 1000), int(step)))
        if len(self._metrics) >= self._flush_every:
            self.flush()

    def log_metrics(self, metrics: Mapping[str, float], step: int = 0) -> None:
        """Buffer several metrics at one step."""
        for key, value in metrics.items():
            self.log_metric(key, value, step)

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
        """Send what is buffered: each request up to 100 params, 100 tags and 1,000 entries in
        all (MLflow's limits), so a job's whole run is two or three requests (one SQLite
        transaction each)."""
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
