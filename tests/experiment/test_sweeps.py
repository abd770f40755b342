"""Multiruns as researchers run them: on a real MLflow server (checked through its REST API) and
under another sweeper (Optuna, which needs the main app's scalar objective).

The jobs are the cheapest real ones: the bundled primitives file as the demonstration (nothing
to drive), the human-defined library (nothing to generate), 20 episodes, no library search.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from macrolab.experiment import pipeline, tracking

CHEAP = [
    "macros=human_table1",
    "demonstrator=file",
    "training.episodes=20",
    "training.eval_every=20",
    "training.checkpoint_every=20",
    "evaluation.beam_search.enabled=false",
]


def _cheap() -> list[str]:
    from macrolab.apps.generate import example_csv

    return [*CHEAP, f"demonstrator.path={example_csv()}"]


def _run(args: list[str], cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy", PYTHONWARNINGS="ignore")
    env.pop("MACROLAB_ROOT", None)
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _rest(base: str, endpoint: str, body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(
        f"{base}/api/2.0/mlflow/{endpoint}", data=data, headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


@pytest.fixture
def mlflow_server(tmp_path):
    """A real ``mlflow server`` on 127.0.0.1 (its own database and artifact folder), ended after."""
    port = _free_port()
    log = open(tmp_path / "server.log", "w")  # noqa: SIM115 - closed below
    server = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
         "--backend-store-uri", tracking.sqlite_uri(tmp_path / "server" / "mlflow.db"),
         "--artifacts-destination", str(tmp_path / "server" / "artifacts"), "--workers", "1"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 180
        while True:
            assert server.poll() is None, (tmp_path / "server.log").read_text()[-2000:]
            try:
                urllib.request.urlopen(f"{base}/health", timeout=2).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "mlflow server did not answer in 180 s"
                time.sleep(0.5)
        yield base
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(timeout=30)
        log.close()


@pytest.mark.slow
def test_a_multirun_on_a_server_is_a_parent_run_with_its_jobs_as_children(tmp_path, mlflow_server):
    base = mlflow_server
    done = _run(["macrolab.apps.main", "seed=0,1", *_cheap(), "tracking=server",
                 f"tracking.uri={base}", "tracking.experiment=served"], tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    experiment = _rest(base, "experiments/get-by-name?experiment_name=served")["experiment"]
    runs = _rest(base, "runs/search", {"experiment_ids": [experiment["experiment_id"]]})["runs"]

    def tags(run: dict) -> dict[str, str]:
        return {t["key"]: t["value"] for t in run["data"].get("tags", [])}

    (parent,) = [r for r in runs if tags(r).get(tracking.RUN_KIND_TAG) == "multirun"]
    children = [r for r in runs if r is not parent]
    parent_id = parent["info"]["run_id"]
    assert parent["info"]["status"] == "FINISHED"
    assert sorted(r["info"]["run_name"] for r in children) == ["seed=0", "seed=1"]
    for child in children:
        assert tags(child)[tracking.PARENT_RUN_TAG] == parent_id
        assert child["info"]["status"] == "FINISHED"
        assert tags(child)["arm"] == "human"
    listed = _rest(base, f"artifacts/list?run_id={parent_id}")
    assert {"report.txt", "comparison.png"} <= {f["path"] for f in listed.get("files", [])}
    # stored once: on a server the job folder keeps only where its run is
    (job,) = [Path(tags(r)["output_dir"]) for r in children if tags(r)["seed"] == "0"]
    assert sorted(p.name for p in job.iterdir()) == [".hydra", "macrolab.log", "mlflow_run.json"]
    # a single job goes into its own experiment, so the report of "served" never mixes it in
    one = _run(["macrolab.apps.main", "hydra.mode=RUN", "seed=7", *_cheap(), "tracking=server",
                f"tracking.uri={base}", "tracking.experiment=served"], tmp_path)  # fmt: skip
    assert one.returncode == 0, one.stderr[-3000:]
    single = _rest(base, "experiments/get-by-name?experiment_name=served-single")["experiment"]
    (alone,) = _rest(base, "runs/search", {"experiment_ids": [single["experiment_id"]]})["runs"]
    assert tags(alone)[tracking.RUN_KIND_TAG] == "single"
    shown = _run(["macrolab.apps.report", "tracking=server", f"tracking.uri={base}",
                  "tracking.experiment=served"], tmp_path)  # fmt: skip
    assert shown.returncode == 0, shown.stderr[-2000:]
    assert "\nhuman             2 " in shown.stdout  # the multirun's two jobs, not the single one


@pytest.mark.slow
def test_optuna_minimises_the_main_apps_objective(tmp_path):
    """``hydra/sweeper=optuna`` needs a float from each job: the section time, or the penalty.

    The sampler's seed is fixed: unseeded, TPE draws the same ``seed`` twice one time in four,
    and the report rightly counts a repeated job once."""
    done = _run(["macrolab.apps.main", "hydra/sweeper=optuna", "hydra.sweeper.n_trials=2",
                 "hydra.sweeper.n_jobs=1", "hydra.sweeper.params={seed: 'range(0,4)'}",
                 "hydra.sweeper.sampler.seed=0",
                 *_cheap(), "tracking.experiment=optuna", "simulator.end_m=390"],
                 tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Best value:" in done.stdout + done.stderr
    best = float((done.stdout + done.stderr).split("Best value:")[1].split()[0])
    uri = tracking.sqlite_uri(tmp_path / "outputs" / "mlflow.db")
    from macrolab.experiment import report

    records = report.load_runs(uri, "optuna")
    assert len({r.params["seed"] for r in records}) == 2
    objectives = [r.metrics[pipeline.OBJECTIVE] for r in records]
    assert best == pytest.approx(min(objectives))
    for record in records:  # 20 episodes do not finish the section: the documented penalty
        assert pipeline.OBJECTIVE in record.metrics
        expected = pipeline.objective_s(
            record.metrics.get(tracking.EVAL_SECTION_TIME),
            record.metrics["eval/progress_m"],
            float(record.params["simulator.end_m"]) - float(record.params["simulator.start_m"]),
            float(record.params["training.max_episode_s"]),
        )
        assert record.metrics[pipeline.OBJECTIVE] == pytest.approx(expected)


def test_objective_penalises_an_unfinished_run_above_any_finish():
    finished = pipeline.objective_s(15.2, 390.0, 390.0, 60.0)
    stopped_late = pipeline.objective_s(None, 300.0, 390.0, 60.0)
    stopped_early = pipeline.objective_s(float("nan"), 10.0, 390.0, 60.0)
    assert finished == 15.2
    assert 60.0 < stopped_late < stopped_early <= 120.0
    assert stopped_late == pytest.approx(60.0 * (1 + 90 / 390))


def test_swept_keys_and_run_names():
    keys = tracking.swept_keys(
        ["seed=0,1", "k=8", "hydra.launcher.n_jobs=4"],
        {"macros": "human_table1,pbd", "seed": "range(0,5)"},
    )
    assert keys == ["macros", "seed"]
    assert tracking.swept_keys(["macros=pbd"], {"macros": "human_table1,pbd"}) == []
    assert tracking.swept_keys([], {"k": "interval(4, 80)"}) == ["k"]
    job = ["macros=pbd", "seed=3", "k=8", "demonstrator.races=1"]
    assert tracking.run_name(job, ["seed", "macros"], "x") == "macros=pbd,seed=3"
    assert tracking.run_name(job, None, "x") == "demonstrator.races=1,k=8,macros=pbd,seed=3"
    assert tracking.run_name([], [], "pbd-seed3") == "pbd-seed3"
