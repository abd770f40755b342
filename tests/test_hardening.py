"""Faults and hostile input around the apps: a killed writer's leftovers, Ctrl-C while a command
imports, bad options, text for a number, passwords in URIs, a tracking store checked first,
runs too big for the machine. Each is one line (or cleaned up), as the README promises."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from macrolab import registry
from macrolab.config import SKIP_RESOURCE_CHECK_ENV
from macrolab.errors import ConfigError, MacrolabError, mask_passwords, user_error_message
from macrolab.execution.training import TrainingSettings
from macrolab.experiment.tracking import check_store
from macrolab.files import atomic_write_text

WRITER = """
import sys, time
from macrolab.files import atomic_write_bytes
def slow(handle):
    handle.write(b"partial" * 1000)
    handle.flush()
    print("writing", flush=True)
    time.sleep(60)
atomic_write_bytes(sys.argv[1], slow)
"""


def start_writer(path: Path) -> subprocess.Popen:
    writer = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    assert writer.stdout.readline().strip() == "writing"
    return writer


def test_a_killed_writers_temp_file_is_swept_at_the_next_write_and_a_live_ones_kept(tmp_path):
    killed = start_writer(tmp_path / "checkpoint.npz")
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    (left,) = tmp_path.glob(".checkpoint.npz.*.tmp")  # what a SIGKILL leaves
    alive = start_writer(tmp_path / "other.npz")
    try:
        atomic_write_text(tmp_path / "evaluation.json", "{}\n")
        assert not left.exists()
        assert len(list(tmp_path.glob(".other.npz.*.tmp"))) == 1  # its writer still runs
    finally:
        alive.kill()
        alive.wait()
    assert sorted(p.name for p in tmp_path.iterdir())[-1] == "evaluation.json"


def test_a_bad_option_of_macrolab_components_is_one_line(capsys):
    from macrolab.apps.components import main

    with pytest.raises(SystemExit) as exited:
        main(["--kind", "nope"])
    assert exited.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: argument --kind: invalid choice: 'nope'")


#: Run a command with SIGINT at its default, as from a terminal: a suite started in the
#: background (``cmd &``) inherits SIGINT ignored, and a command then rightly ignores Ctrl-C.
#: ``exec`` keeps the process (its pid) and the default disposition.
WITH_CTRL_C = [
    sys.executable, "-c",
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "os.execv(sys.argv[1], sys.argv[1:])",
]  # fmt: skip


def test_ctrl_c_while_a_command_imports_is_one_line_and_exit_130():
    script = Path(sys.executable).with_name("macrolab-components")
    if not script.exists():
        pytest.skip("macrolab is not installed with its console scripts in this environment")
    process = subprocess.Popen(
        [*WITH_CTRL_C, str(script), "--params"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # numpy loaded: macrolab's import has begun
        try:
            if "_multiarray_umath" in Path(f"/proc/{process.pid}/maps").read_text():
                break
        except FileNotFoundError:
            break
        time.sleep(0.002)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip().splitlines() == ["interrupted"], err


def test_text_for_a_number_is_one_line_naming_the_key():
    with pytest.raises(ConfigError, match=r"reward.off_track_penalty must be a number, got 'abc'"):
        registry.check_config("reward", {"name": "progress", "off_track_penalty": "abc"})


def test_passwords_in_uris_are_masked_in_messages():
    text = "tracking.uri http://bob:s3cret@host:5000 or postgresql+psycopg2://u:p@db/x"
    assert (
        mask_passwords(text)
        == "tracking.uri http://bob:***@host:5000 or postgresql+psycopg2://u:***@db/x"
    )
    assert "s3cret" not in user_error_message(MacrolabError(text))
    with pytest.raises(ConfigError) as refused:
        check_store("http://bob:s3cret@127.0.0.1:9")  # nothing listens on port 9
    assert "s3cret" not in str(refused.value) and "bob:***@127.0.0.1:9" in str(refused.value)


def test_a_bogus_tracking_uri_stops_the_main_job_before_any_work(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "macrolab.apps.main", "hydra.mode=RUN", "tracking.uri=bogus://x"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: tracking.uri 'bogus://x': expected sqlite:////abs/path.db, an http(s):// MLflow "
        "server or a database URL (sqlite, http, https, postgresql, mysql, mssql, databricks, file)"
    ]
    assert list(tmp_path.iterdir()) == []  # no demonstration, no job folder


def test_a_run_too_big_for_the_machine_is_refused_with_its_estimate(monkeypatch):
    with pytest.raises(
        ConfigError, match=r"training.episodes=1,000,000,000,000 needs about 72.0 TB"
    ):
        TrainingSettings.from_config({"episodes": 10**12})
    monkeypatch.setenv(SKIP_RESOURCE_CHECK_ENV, "1")
    assert TrainingSettings.from_config({"episodes": 10**12}).episodes == 10**12


def test_selection_too_long_for_the_machine_is_refused_before_it_starts():
    from macrolab.config import check_selection_resources

    with pytest.raises(ConfigError, match=r"selecting k=40 of .* would take at least about"):
        check_selection_resources(40, 10**6, 10**14, 1e9)  # time, not memory
    check_selection_resources(40, 27_000, 135_000, 1500)  # the paper's setting: fine
