"""MLflow tracking conventions against a real embedded (SQLite) store."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from macrolab.experiment import tracking
from macrolab.experiment.tracking import JobTracker, flatten, sqlite_path, sqlite_uri


def test_sqlite_uri_round_trip(tmp_path):
    uri = sqlite_uri(tmp_path / "sub" / "mlflow.db")
    assert uri.startswith("sqlite:////")
    assert sqlite_path(uri) == (tmp_path / "sub" / "mlflow.db").resolve()
    assert sqlite_path("http://localhost:5000") is None


def test_parallel_first_use_of_a_fresh_database_creates_one_experiment(tmp_path):
    uri = sqlite_uri(tmp_path / "mlflow.db")
    code = (
        "import sys; from macrolab.experiment.tracking import prepare_store; "
        "print(prepare_store(sys.argv[1], 'race'))"
    )
    jobs = [
        subprocess.Popen([sys.executable, "-c", code, uri], stdout=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    ids = [job.communicate(timeout=120)[0].strip() for job in jobs]
    assert all(job.returncode == 0 for job in jobs)
    assert len(set(ids)) == 1 and ids[0]
    experiments = tracking.client(uri).search_experiments()
    assert [e.name for e in experiments if e.name == "race"] == ["race"]


def test_flatten_nested_config():
    flat = flatten({"a": {"b": 1, "c": {"d": [1, 2]}}, "e": None})
    assert flat == {"a.b": "1", "a.c.d": "[1, 2]", "e": "None"}


def test_job_tracker_logs_params_metrics_tags_and_status(mlflow_uri):
    uri = mlflow_uri
    params = {f"group{i}": {f"key{j}": j for j in range(30)} for i in range(5)}  # 150 params
    params["long"] = "x" * 7000
    with JobTracker(uri, "exp", run_name="r", tags={"arm": "pbd", "seed": 3}, flush_every=700) as t:
        t.log_params(params)
        t.log_series(tracking.TRAIN_RETURN, [float(i) for i in range(2500)], first_step=1)
        t.log_metric(tracking.EVAL_SECTION_TIME, 14.25)
        t.log_text("hello", "notes/hello.txt")
    client = tracking.client(uri)
    run = client.get_run(t.run_id)
    assert run.info.status == "FINISHED"
    assert run.data.tags["arm"] == "pbd" and run.data.tags["seed"] == "3"
    assert len(run.data.params) == 151
    assert run.data.params["group4.key29"] == "29"
    assert run.data.params["long"].endswith("...(cut)") and len(run.data.params["long"]) <= 6000
    history = client.get_metric_history(t.run_id, tracking.TRAIN_RETURN)
    assert len(history) == 2500 and {m.step for m in history} == set(range(1, 2501))
    assert math.isclose(run.data.metrics[tracking.EVAL_SECTION_TIME], 14.25)
    assert [a.path for a in client.list_artifacts(t.run_id, "notes")] == ["notes/hello.txt"]


def test_failed_job_is_marked_failed_and_keeps_its_metrics(mlflow_uri):
    uri = mlflow_uri
    with pytest.raises(RuntimeError), JobTracker(uri, "exp") as t:
        t.log_metric(tracking.TRAIN_RETURN, 1.0, step=1)
        raise RuntimeError("boom")
    run = tracking.client(uri).get_run(t.run_id)
    assert run.info.status == "FAILED"
    assert run.data.metrics[tracking.TRAIN_RETURN] == 1.0


def test_run_tags_from_config():
    cfg = {
        "arm": "pbd",
        "seed": 2,
        "selector": {"name": "maximin"},
        "distance": {"name": "diff"},
        "learner": {"name": "monte_carlo"},
        "simulator": {"name": "track_driving"},
    }
    assert tracking.run_tags(cfg, multirun="/x") == {
        "arm": "pbd",
        "seed": "2",
        "selector": "maximin",
        "distance": "diff",
        "learner": "monte_carlo",
        "simulator": "track_driving",
        "multirun": "/x",
    }
