"""Ctrl-C and SIGKILL of a real ``macrolab`` multirun: 3 jobs on 2 joblib/loky workers, MLflow.

Ctrl-C is SIGINT to the whole process group, as a terminal sends it: every job saves its
checkpoint, every MLflow run is KILLED, the job not yet started does not start, the launcher
prints one ``resume:`` line per job and exits 130. SIGKILL of the launcher: no worker outlives it by 5 s, and the runs it left RUNNING
are marked FAILED at the next start. Tiny settings (one race of one lap, the human-defined
macros so nothing is generated); each multirun takes about a minute on a loaded 2-core box.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from macrolab.experiment import report, tracking

COMMAND = [
    sys.executable, "-m", "macrolab.apps.main", "macros=human_table1", "seed=0,1,2",
    "demonstrator.races=1", "demonstrator.laps=1", "training.episodes=100000",
    "training.eval_every=20", "training.checkpoint_every=20", "tracking.experiment=stop",
    "evaluation.beam_search.enabled=false",
]  # fmt: skip
# one worker runs both (pytest-xdist): the SIGKILL test counts the runs the Ctrl-C test left
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("multirun-interrupts")]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("interrupts")


def start_and_wait_for_training(root: Path) -> tuple[subprocess.Popen, list[Path]]:
    """Start the multirun in its own process group; return once both jobs have checkpoints."""
    before = set(root.glob("outputs/multirun/*/*/*/training/checkpoint.npz"))
    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy", PYTHONWARNINGS="ignore")
    process = subprocess.Popen(
        COMMAND, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 400
    while True:
        found = set(root.glob("outputs/multirun/*/*/*/training/checkpoint.npz")) - before
        if len(found) == 2:
            return process, sorted(found)
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            raise AssertionError(process.communicate()[1][-3000:])
        time.sleep(0.1)


def group_alive(pgid: int) -> list[str]:
    found = subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True)
    return found.stdout.split()


def statuses(root: Path) -> list[str]:
    uri = tracking.sqlite_uri(root / "outputs" / "mlflow.db")
    return sorted(r.status for r in report.load_runs(uri, "stop", finished_only=False))


def test_ctrl_c_saves_every_job_kills_every_run_and_prints_how_to_resume(root):
    process, checkpoints = start_and_wait_for_training(root)
    os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=180)
    assert process.returncode == 130, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    lines = err.strip().splitlines()
    resume = [line for line in lines if line.startswith("resume: macrolab hydra.mode=RUN")]
    assert len(resume) == 3, err[-3000:]
    (waiting,) = [line for line in resume if line.endswith("# not started")]
    assert "seed=2" in waiting and "training.resume=" not in waiting
    for checkpoint in checkpoints:  # one line per job, each naming that job's checkpoint
        assert sum(f"training.resume={checkpoint}" in line for line in resume) == 1
        assert checkpoint.is_file()
    assert lines[-1].startswith("interrupted: 3 jobs stopped")
    assert statuses(root) == ["KILLED", "KILLED"]
    deadline = time.monotonic() + 5  # the target: no worker alive 5 s after the launcher exits
    while group_alive(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert group_alive(process.pid) == []


def test_sigkill_of_the_launcher_leaves_no_worker_and_its_runs_fail_at_the_next_start(root):
    process, _ = start_and_wait_for_training(root)
    os.kill(process.pid, signal.SIGKILL)
    process.communicate(timeout=60)
    deadline = time.monotonic() + 5
    while group_alive(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert group_alive(process.pid) == []  # no worker, no resource tracker, 5 s after
    assert statuses(root) == ["KILLED", "KILLED", "RUNNING", "RUNNING"]
    uri = tracking.sqlite_uri(root / "outputs" / "mlflow.db")
    tracking.prepare_store(uri, "stop")  # what the next start does first
    assert statuses(root) == ["FAILED", "FAILED", "KILLED", "KILLED"]
