"""A full disk: one line naming the file, no half-written output, a tracking store whole or absent.

The disk is made full for one process with ``RLIMIT_FSIZE`` (what ``ulimit -f`` sets): every
write past the limit fails with EFBIG, as a full disk fails with ENOSPC, and neither names the
file. No root, no mount: this works on any machine CI runs on.
"""

from __future__ import annotations

import resource
import sqlite3
import subprocess
import sys

import pytest

from macrolab.errors import MacrolabError, user_error_message
from macrolab.experiment.tracking import prepare_store, sqlite_store_problem, sqlite_uri


def limited(max_bytes: int):
    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (max_bytes, max_bytes))

    return preexec


def run(args, cwd, max_bytes):
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
        preexec_fn=limited(max_bytes),
    )  # fmt: skip


def one_error_line(done) -> str:
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], done.stderr
    return errors[0]


def test_a_write_past_the_limit_is_one_line_naming_the_file(tmp_path):
    # first unlimited, so numba's cache of the compiled distances is written (a fresh clone has
    # none, and numba's own cache write past the limit fails naming no file); then 20 kB:
    # Hydra's files and the library fit, the figure does not
    warm = run(
        ["-m", "macrolab.apps.generate", "output=warm", "k=10"], tmp_path, resource.RLIM_INFINITY
    )
    assert warm.returncode == 0, warm.stderr[-2000:]
    done = run(["-m", "macrolab.apps.generate", "output=out", "k=10"], tmp_path, 20_000)
    line = one_error_line(done)
    assert line.startswith("error: file size limit reached writing ") and "macros.png" in line
    assert not list((tmp_path / "out").glob(".*.tmp"))  # no temporary file left behind


def test_a_limit_too_small_for_hydras_own_files_is_found_first(tmp_path):
    done = run(["-m", "macrolab.apps.generate", "output=out", "k=10"], tmp_path, 4_000)
    assert "ulimit -f allows 4,000 bytes" in one_error_line(done)
    assert list(tmp_path.iterdir()) == []


STORE = """
from macrolab.errors import exit_on_user_error
from macrolab.errors import MacrolabError, user_error_message
from macrolab.experiment.tracking import prepare_store, sqlite_uri
exit_on_user_error(prepare_store)(sqlite_uri("mlruns/mlflow.db"), "full")
"""


@pytest.mark.slow  # two MLflow schema migrations (~10 s each on a loaded machine)
def test_the_tracking_store_is_whole_or_absent_and_works_once_space_is_back(tmp_path):
    done = run(["-c", STORE], tmp_path, 100_000)  # the migrated schema needs ~0.5 MB
    line = one_error_line(done)
    db = tmp_path / "mlruns" / "mlflow.db"  # EFBIG (a copy of the store template) or ENOSPC
    assert line.startswith(
        (
            f"error: no space left on device writing {db}",
            f"error: file size limit reached writing {db}",
        )
    ), line
    assert sorted(p.name for p in (tmp_path / "mlruns").iterdir()) == ["mlflow.db.lock"]
    # the space is back: the store is made whole and used
    uri = sqlite_uri(tmp_path / "mlruns" / "mlflow.db")
    assert prepare_store(uri, "full")
    assert sqlite_store_problem(tmp_path / "mlruns" / "mlflow.db") is None


def test_a_half_migrated_store_says_what_to_do(tmp_path):
    db = tmp_path / "mlflow.db"
    with sqlite3.connect(db) as connection:  # what an interrupted upgrade leaves
        connection.execute("CREATE TABLE alembic_version (version_num TEXT)")
        connection.execute("CREATE TABLE _alembic_tmp_endpoints (id INTEGER)")
    with pytest.raises(MacrolabError) as refused:
        prepare_store(sqlite_uri(db), "x")
    line = user_error_message(refused.value)
    assert "half-migrated" in line and f"mv {db} {db}.damaged" in line
