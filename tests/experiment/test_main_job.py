"""The main job as a user runs it: a real parallel multirun, MLflow, the report, the notebook.

Tiny settings (one demonstration race of one lap, 8 macros, 40 episodes) keep it to seconds
per job; everything else is the real thing: the ``macrolab`` Hydra app, the joblib launcher
running 4 jobs at once on a fresh SQLite database, the scripted driver, the generation stage,
compiled training, MLflow, ``macrolab-report`` and the notebook via nbclient.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from macrolab.experiment import report, tracking

TINY = [
    "demonstrator.races=1",
    "demonstrator.laps=1",
    "k=8",
    "training.episodes=40",
    "training.eval_every=20",
    "training.checkpoint_every=20",
    "tracking.experiment=tiny",
]
NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "paper_comparison.ipynb"


def _run(args: list[str], cwd: Path, timeout: int = 400) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy", PYTHONWARNINGS="ignore")
    env.pop("MACROLAB_ROOT", None)
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


#: the tests of the ``multirun`` fixture (36 s) stay on one pytest-xdist worker, so it runs once
ON_THE_MULTIRUN = pytest.mark.xdist_group("main-job-multirun")


@pytest.fixture(scope="module")
def multirun(tmp_path_factory):
    """``macrolab seed=0,1`` (both arms: 4 jobs) with 4 parallel joblib workers, fresh database."""
    root = tmp_path_factory.mktemp("main-job")
    done = _run(["macrolab.apps.main", "seed=0,1", "hydra.launcher.n_jobs=4", *TINY], root)
    assert done.returncode == 0, done.stderr[-3000:]
    return root, done


@pytest.mark.slow
@ON_THE_MULTIRUN
def test_four_parallel_jobs_on_a_fresh_database_are_all_recorded(multirun):
    root, done = multirun
    uri = tracking.sqlite_uri(root / "outputs" / "mlflow.db")
    records = report.load_runs(uri, "tiny", finished_only=False)
    assert len(records) == 4
    assert {r.status for r in records} == {"FINISHED"}
    assert sorted((r.tags["arm"], r.tags["seed"]) for r in records) == [
        ("human", "0"), ("human", "1"), ("pbd", "0"), ("pbd", "1")
    ]  # fmt: skip
    assert len({r.tags["multirun"] for r in records}) == 1
    for record in records:
        assert (
            record.tags["simulator"] == "track_driving" and record.tags["learner"] == "monte_carlo"
        )
        assert record.params["simulator.section"] == "default" and record.params["k"] == "8"
        for metric in (
            tracking.EVAL_COMPLETED, tracking.EVAL_LATERAL_DEV, tracking.EVAL_ZIGZAG,
            tracking.DEMO_SECTION_TIME,
        ):  # fmt: skip
            assert metric in record.metrics
        assert 10.0 < record.metrics[tracking.DEMO_SECTION_TIME] < 25.0
        assert "macros/beam_section_time_s" in record.metrics  # what the library allows
    # the two seeds of an arm share one library (one demonstration, deterministic Maximin), so
    # the beam search ran once per arm and the other job read it from the cache
    assert len(list((root / "outputs" / "cache" / "beam_search").glob("*.json"))) == 2
    client = tracking.client(uri)
    pbd = next(r for r in records if r.tags["arm"] == "pbd")
    assert pbd.tags["selector"] == "maximin" and pbd.tags["distance"] == "diff"
    history = client.get_metric_history(pbd.run_id, tracking.TRAIN_RETURN)
    assert sorted(m.step for m in history) == list(range(1, 41))

    def files(path=None):
        return {a.path for a in client.list_artifacts(pbd.run_id, path)}

    assert {"config.yaml", "hydra", "macros", "policy", "figures", "training", "demo"} <= files()
    assert {
        "figures/fig4_macros.png",
        "figures/fig5_section_time.png",
        "figures/fig6_paths.png",
    } <= files("figures")
    assert {"policy/MLmodel", "policy/artifacts"} <= files("policy")
    assert "training/checkpoint.npz" not in files("training")  # deleted: the run finished
    assert "hydra/overrides.yaml" in files("hydra")
    # stored once: the job folder holds Hydra's files and a link to the run's artifacts
    job = Path(pbd.tags["output_dir"])
    assert sorted(p.name for p in job.iterdir()) == [".hydra", "artifacts", "macrolab.log"]
    assert (job / "artifacts").is_symlink() and (job / "artifacts" / "result.json").is_file()
    # no NaN logged: a metric left out says why
    for record in records:
        assert all(math.isfinite(v) for v in record.metrics.values())
        if tracking.EVAL_SECTION_TIME not in record.metrics:
            assert record.tags["missing/eval/section_time_s"].startswith("the greedy run did")
        assert record.tags["macrolab.version"] and record.tags["macrolab.run_kind"] == "job"
    # the demonstration is the runs' dataset input, one digest for all
    inputs = {client.get_run(r.run_id).inputs.dataset_inputs[0].dataset.digest for r in records}
    assert len(inputs) == 1
    # one parent run per multirun, holding the report; the jobs are its children, named by
    # their swept values
    (parent,) = client.search_runs(
        [client.get_experiment_by_name("tiny").experiment_id],
        filter_string="tags.`macrolab.run_kind` = 'multirun'",
    )
    assert {r.tags["mlflow.parentRunId"] for r in records} == {parent.info.run_id}
    assert parent.info.status == "FINISHED"
    assert sorted(r.run_name for r in records) == [
        "macros=human_table1,seed=0", "macros=human_table1,seed=1", "macros=pbd,seed=0",
        "macros=pbd,seed=1",
    ]  # fmt: skip
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} >= {
        "report.txt", "comparison.png", "report.json"
    }  # fmt: skip
    assert parent.data.metrics["pbd/runs"] == 2 and "human/completion_rate" in parent.data.metrics
    # The multirun ends by printing the report of its own runs.
    assert "macrolab report: tiny" in done.stdout and "paper (Sung & Cho)" in done.stdout
    sweep = Path(pbd.tags["multirun"])
    assert (sweep / "report.txt").exists() and (sweep / "comparison.png").exists()


@pytest.mark.slow
@ON_THE_MULTIRUN
def test_report_app_prints_the_same_table(multirun):
    root, done = multirun
    shown = _run(["macrolab.apps.report", "tracking.experiment=tiny"], root)
    assert shown.returncode == 0, shown.stderr[-2000:]
    table = shown.stdout.split("macrolab report")[1].splitlines()[2:5]
    assert any(line.startswith("human") for line in table)
    assert "16.032" in shown.stdout
    assert (root / "outputs" / "reports" / "tiny" / "comparison.png").exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["tracking.experiment=nope"], "error: no MLflow experiment 'nope'"),
        (["group_by=[colour]"], "error: group_by: no run has 'colour'; group by a tag"),
        (["filter='params.k = 40'"], "error: MLflow: Expected a quoted string value"),
    ],
    ids=["no-experiment", "group-by", "filter"],
)
def test_report_on_runs_it_cannot_group_or_find_is_one_line(
    multirun, overrides, message, monkeypatch, capsys
):
    """The report app's task in this process (its command line is tested above)."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from macrolab.apps.report import run_report
    from macrolab.errors import exit_on_user_error

    root, _ = multirun
    monkeypatch.chdir(root)
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            cfg = compose(
                "report", ["tracking.experiment=tiny", *overrides], return_hydra_config=True
            )
        HydraConfig.instance().set_config(cfg)  # as Hydra does for a job (${hydra:runtime.cwd})
    finally:
        GlobalHydra.instance().clear()
    job = OmegaConf.masked_copy(cfg, [key for key in cfg if key != "hydra"])  # the task's view
    with pytest.raises(SystemExit) as ended:
        exit_on_user_error(run_report)(job)
    assert ended.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), lines


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["tracking=server", "tracking.uri=http://127.0.0.1:9"],
         "error: tracking.uri http://127.0.0.1:9: no MLflow server answers"),
        (["tracking.uri=foo://bar"], "error: tracking.uri 'foo://bar': expected sqlite:////"),
        ([], "error: no MLflow database at "),
    ],
    ids=["server-down", "bad-scheme", "no-database"],
)  # fmt: skip
def test_report_on_a_store_that_is_not_there_is_one_line(tmp_path, overrides, message):
    done = _run(["macrolab.apps.report", *overrides], tmp_path, timeout=60)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().splitlines()[-1].startswith(message)
    assert not (tmp_path / "outputs").exists()  # no empty database, no report folder


def test_an_output_folder_that_cannot_be_made_is_one_line(tmp_path):
    from macrolab.apps.generate import example_csv

    blocker = tmp_path / "taken"
    blocker.write_text("a file where the output folder should go")
    done = _run(["macrolab.apps.generate", f"input={example_csv()}", "k=3",
                 f"output={blocker / 'library'}"], tmp_path)  # fmt: skip
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().splitlines()[-1] == (
        f"error: {blocker}: not a folder, so Hydra cannot make its run folder {blocker / 'library'}"
    )
    assert "Traceback" not in done.stderr


@pytest.mark.slow
@ON_THE_MULTIRUN
def test_notebook_reproduces_table_and_figures(multirun, tmp_path):
    import nbformat
    from nbclient import NotebookClient

    root, _ = multirun
    os.environ.update(
        MACROLAB_TRACKING_URI=tracking.sqlite_uri(root / "outputs" / "mlflow.db"),
        MACROLAB_EXPERIMENT="tiny",
        MACROLAB_NOTEBOOK_DIR=str(tmp_path),
    )
    backend = os.environ.pop("MPLBACKEND", None)  # the kernel's own (inline), as in Jupyter
    try:
        notebook = nbformat.read(NOTEBOOK, as_version=4)
        NotebookClient(notebook, timeout=180, kernel_name="python3",
                       resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()  # fmt: skip
    finally:
        for key in ("MACROLAB_TRACKING_URI", "MACROLAB_EXPERIMENT", "MACROLAB_NOTEBOOK_DIR"):
            os.environ.pop(key, None)
        if backend is not None:
            os.environ["MPLBACKEND"] = backend
    text = "".join(
        output.get("text", "") for cell in notebook.cells for output in cell.get("outputs", [])
    )
    assert "macrolab report: tiny" in text
    for name in ("fig4_human.png", "fig4_pbd.png", "fig5.png", "fig6.png", "comparison.png"):
        assert (tmp_path / name).stat().st_size > 1000
    shown = [
        output for cell in notebook.cells for output in cell.get("outputs", [])
        if "image/png" in output.get("data", {})
    ]  # fmt: skip
    assert len(shown) >= 5  # Figs. 4 (both arms), 5, 6 and the comparison, shown in the notebook


@pytest.mark.slow
@ON_THE_MULTIRUN
def test_submitit_local_launcher_runs_a_job(multirun):
    root, _ = multirun  # same folder: the demonstration is already cached there
    done = _run(
        ["macrolab.apps.main", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
         "macros=pbd", "seed=0", *TINY, "tracking.experiment=tiny-submitit"],
        root,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    records = report.load_runs(tracking.sqlite_uri(root / "outputs" / "mlflow.db"), "tiny-submitit")
    assert [(r.tags["arm"], r.status) for r in records] == [("pbd", "FINISHED")]


@pytest.mark.parametrize(
    "override, message",
    [
        ("k=0", "error: k must be a whole number > 0, got 0"),
        ("training.episodes=-5", "error: training.episodes must be a whole number > 0, got -5"),
        ("learner.gamma=2", "error: learner.gamma must be in (0, 1], got 2.0"),  # a float
        ("discretiser.tilings=0", "error: discretiser.grid.tilings must be an int >= 1, got 0"),
        (
            "evaluation.beam_search.ghost_mps=[25,-5]",
            "error: evaluation.beam_search.ghost_mps must be a positive speed in m/s or a list "
            "of them, got [25, -5]",
        ),
    ],
)
def test_bad_override_is_one_line_before_any_work(tmp_path, override, message):
    done = _run(["macrolab.apps.main", "hydra.mode=RUN", *TINY, override], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == message
    assert not list((tmp_path / "outputs").glob("cache/demonstrations/*/demo.csv.gz"))
    assert not list((tmp_path / "outputs").glob("**/macro_library.json"))  # no macros either


def test_one_job_on_a_primitives_file(tmp_path):
    """A primitives CSV (no per-tick states) is a demonstration too: the demonstrator's section
    metrics are NaN (there is nothing to cut a passage from), everything else is measured."""
    from macrolab.apps.generate import example_csv

    done = _run(
        ["macrolab.apps.main", "hydra.mode=RUN", "macros=pbd", *TINY[2:], "demonstrator=file",
         f"demonstrator.path={example_csv()}", "evaluation.beam_search.width=4"],
        tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (result,) = (tmp_path / "outputs" / "runs").glob("*/*/artifacts/result.json")
    metrics = json.loads(result.read_text())["metrics"]
    assert metrics["demo/section_passages"] == 0 and math.isnan(metrics["demo/section_time_s"])
    assert metrics["demo/primitives"] == 429 and metrics["macros/candidates"] > 0
    assert metrics["macros/beam_section_time_s"] > 0 and metrics["eval/decisions"] > 0


@pytest.mark.slow
def test_ctrl_c_in_a_job_is_one_line_and_the_run_is_killed_not_failed(tmp_path):
    import signal
    import time

    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy", PYTHONWARNINGS="ignore")
    env.pop("MACROLAB_ROOT", None)
    command = [sys.executable, "-m", "macrolab.apps.main", "hydra.mode=RUN", "macros=human_table1",
               *TINY, "training.episodes=100000", "evaluation.beam_search.enabled=false"]  # fmt: skip
    process = subprocess.Popen(
        command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("outputs/runs/*/*/training/checkpoint.npz")):  # training runs
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err[-2000:]
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: interrupted after episode") and "Traceback" not in err
    assert "training.resume=" in last  # how to continue
    uri = tracking.sqlite_uri(tmp_path / "outputs" / "mlflow.db")
    (record,) = report.load_runs(uri, "tiny-single", finished_only=False)  # a single job's
    assert record.status == "KILLED"


def test_a_bad_value_anywhere_in_a_sweep_stops_it_before_the_first_job(tmp_path):
    done = _run(["macrolab.apps.main", *TINY, "seed=0,1", "training.episodes=40,-5"], tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().splitlines()[-1] == (
        "error: seed=0 macros=human_table1 training.episodes=-5: training.episodes must be a "
        "whole number > 0, got -5"
    )
    assert not (tmp_path / "outputs").exists()  # no job ran, no database, no sweep folder


def test_a_bad_combination_of_swept_values_stops_the_sweep_before_its_first_job(monkeypatch):
    """Each value is fine with the other key's first value; one pair of them is not."""
    from macrolab.apps.hydra_app import command_line_error
    from macrolab.apps.main import _check_job

    sweep = [
        "-m",
        *TINY,
        "discretiser.tilings=1,5",
        "discretiser.features.progress_frac.bins=30,300",
    ]
    problem = command_line_error("config", sweep, check_job=_check_job)
    assert problem == (
        "seed=0 macros=human_table1 discretiser.tilings=5 discretiser.features.progress_frac.bins"
        "=300: discretiser.grid: 5 tilings of 22500 cells make more state codes than an int64 "
        "holds; use fewer tilings or bins"
    )
    monkeypatch.setattr("macrolab.apps.hydra_app.MAX_CHECKED_JOBS", 2)  # too big: each value once
    assert command_line_error("config", sweep, check_job=_check_job) is None


@pytest.mark.slow
def test_a_resumed_job_logs_the_whole_curve_in_its_run(tmp_path):
    """A job continued from a checkpoint (here a finished 40-episode one, taken to 60) holds
    every episode and evaluation in its MLflow run, as an uninterrupted run does."""
    base = ["macrolab.apps.main", "hydra.mode=RUN", "macros=human_table1", *TINY,
            "evaluation.beam_search.enabled=false", "training.keep_checkpoint=true"]  # fmt: skip
    first = _run(base, tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    (checkpoint,) = tmp_path.glob("outputs/runs/*/*/training/checkpoint.npz")
    more = _run([*base, "training.episodes=60", f"training.resume={checkpoint}"], tmp_path)
    assert more.returncode == 0, more.stderr[-2000:]
    uri = tracking.sqlite_uri(tmp_path / "outputs" / "mlflow.db")
    records = report.load_runs(uri, "tiny-single", finished_only=False)
    (resumed,) = [r for r in records if r.params.get("training.episodes") == "60"]
    history = tracking.client(uri).get_metric_history(resumed.run_id, tracking.TRAIN_RETURN)
    assert sorted(m.step for m in history) == list(range(1, 61))
    evaluations = tracking.client(uri).get_metric_history(resumed.run_id, "eval/progress_completed")
    assert sorted(m.step for m in evaluations) == [20, 40, 60]
