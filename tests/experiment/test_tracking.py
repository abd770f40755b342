"""MLflow tracking conventions against a real embedded (SQLite) store."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@given(
    st.lists(st.one_of(st.floats(-1e6, 1e6), st.just(math.nan)), max_size=300),
    st.integers(1, 50),
)
@settings(max_examples=60, deadline=None)
def test_curve_points_are_window_means_of_the_finite_values(values, points):
    steps, means = tracking.curve_points(values, points=points)
    n = len(values)
    assert len(steps) <= points and np.all(np.diff(steps) > 0) and np.isfinite(means).all()
    window = max(1, math.ceil(n / points)) if n else 1
    expected = []
    for start in range(0, n, window):
        part = [v for v in values[start : start + window] if np.isfinite(v)]
        if part:
            expected.append((min(start + window, n), float(np.mean(part))))
    assert [int(s) for s in steps] == [s for s, _ in expected]
    assert np.allclose(means, [m for _, m in expected], rtol=1e-9, atol=1e-6)


def test_short_curves_are_logged_every_episode():
    steps, means = tracking.curve_points([3.0, math.nan, 1.0], points=200)
    assert steps.tolist() == [1, 3] and means.tolist() == [3.0, 1.0]


def test_a_new_store_is_a_copy_of_the_migrated_template(tmp_path, monkeypatch):
    """The schema migrations run once per machine (here: per cache folder); each new database
    is a copy, which MLflow opens as its own (the Default experiment added, runs logged)."""
    monkeypatch.setenv("MACROLAB_CACHE_DIR", str(tmp_path / "cache"))
    first, second = tmp_path / "a" / "mlflow.db", tmp_path / "b" / "mlflow.db"
    tracking.create_sqlite_store(sqlite_uri(first))
    (template,) = (tmp_path / "cache").glob("mlflow-*-empty.db")
    stamp = template.stat().st_mtime_ns
    tracking.create_sqlite_store(sqlite_uri(second))
    assert template.stat().st_mtime_ns == stamp  # not made again
    assert first.read_bytes() == second.read_bytes() == template.read_bytes()
    assert not list(tmp_path.glob("*/.*tmp"))  # nothing half written left
    uri = sqlite_uri(second)
    with JobTracker(uri, "exp", run_name="r") as t:
        t.log_curve(tracking.TRAIN_RETURN, np.arange(1000.0), points=10)
    client = tracking.client(uri)
    assert {e.name for e in client.search_experiments()} == {"Default", "exp"}
    history = client.get_metric_history(t.run_id, tracking.TRAIN_RETURN)
    assert sorted(m.step for m in history) == list(range(100, 1001, 100))
    run = client.get_run(t.run_id)
    assert 0 < run.data.metrics[tracking.MLFLOW_SECONDS] < 60
    tracking.create_sqlite_store(sqlite_uri(second))  # an existing store is left as it is
    assert client.get_run(t.run_id).info.status == "FINISHED"


def test_a_nan_metric_is_left_out_and_a_tag_says_why(mlflow_uri):
    with JobTracker(mlflow_uri, "exp", system_metrics=False) as t:
        t.log_metric(tracking.EVAL_SECTION_TIME, math.nan, missing="the greedy run did not finish")
        t.log_metrics({tracking.EVAL_ZIGZAG: float("inf"), tracking.EVAL_COMPLETED: 0.0})
        t.log_metric(tracking.EVAL_SECTION_TIME, None, missing="a second reason is not kept")
    run = tracking.client(mlflow_uri).get_run(t.run_id)
    assert set(run.data.metrics) == {tracking.EVAL_COMPLETED, tracking.MLFLOW_SECONDS}
    assert run.data.tags["missing/eval/section_time_s"] == "the greedy run did not finish"
    assert run.data.tags["missing/eval/zigzag"].startswith("not measured")
    assert run.data.tags[tracking.VERSION_TAG] and tracking.GIT_COMMIT_TAG in run.data.tags
