"""``macrolab-train``: configs composed as a user would, the app end to end, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from macrolab.apps.train import run

from .test_paths_agree import driving_library

SHORT = [
    "simulator.end_m=150.0",
    "training.episodes=6",
    "training.eval_every=3",
    "training.checkpoint_every=3",
    "training.progress=false",
]


def compose_train(overrides):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose(config_name="train", overrides=overrides)


@pytest.fixture
def library_file(tmp_path):
    path = tmp_path / "library.json"
    driving_library().save(path)
    return path


def test_default_config_composes_to_the_documented_defaults():
    cfg = compose_train(["library=x.json"])
    assert cfg.simulator.name == "track_driving"
    assert cfg.discretiser.name == "grid"
    assert list(cfg.discretiser.features) == [
        "progress_frac", "lateral_m", "heading_error_rad", "speed_mps"
    ]  # fmt: skip
    # the main job's settings (tests/test_defaults.py compares them key by key)
    assert cfg.reward.name == "progress" and cfg.learner.name == "monte_carlo"
    assert cfg.discretiser.tilings == 4 and cfg.learner.gamma == 0.99
    assert cfg.simulator.end_m is None  # the simulator's own section (a lap)
    assert cfg.training.episodes == 8000 and cfg.learner.first_visit is False
    for group, option in [("learner", "q_learning"), ("discretiser", "quantile"),
                          ("reward", "section_time"), ("reward", "time_only")]:  # fmt: skip
        assert compose_train(["library=x", f"{group}={option}"])[group].name == option


def test_run_trains_and_writes_results(tmp_path, library_file):
    cfg = compose_train([f"library={library_file}", *SHORT])
    lines = []
    result = run(cfg, tmp_path / "out", echo=lines.append)
    assert result.path_used == "compiled"
    for name in ("q_table.npz", "curves.csv", "curves.npz", "evaluation.json", "eval_path.csv",
                 "checkpoint.npz"):  # fmt: skip
        assert (tmp_path / "out" / name).is_file(), name
    document = json.loads((tmp_path / "out" / "evaluation.json").read_text())
    assert document["episodes"] == 6 and document["n_macros"] == 6
    assert "greedy eval" in lines[0] and "6 macros" in lines[0]


def test_shipped_library_resolves_from_the_package(tmp_path):
    cfg = compose_train(
        [
            "library=pkg://macrolab.conf/macro_libraries/human_table1.yaml",
            *SHORT,
            "training.episodes=2",
        ]  # fmt: skip
    )
    result = run(cfg, tmp_path / "out", echo=lambda _: None)
    assert result.q.shape[1] == 40


def cli(args, cwd):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "macrolab.apps.train", *args],
        cwd=cwd, capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip


def test_cli_bad_input_is_one_line_before_work(tmp_path, library_file):
    missing = cli(["library=" + str(tmp_path / "nope.json")], tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [f"error: {tmp_path / 'nope.json'}: no such file"]
    wrong = tmp_path / "wrong.json"
    wrong.write_text(library_file.read_text().replace('"schema_version": 1', '"schema_version": 7'))
    other = cli([f"library={wrong}"], tmp_path)
    assert other.returncode == 2 and "schema_version is 7" in other.stderr
    assert len(other.stderr.strip().splitlines()) == 1
    feature = cli([f"library={library_file}", "+discretiser.features.grip=[0.5]"], tmp_path)
    assert feature.returncode == 2 and "'grip' is not an observation feature" in feature.stderr
    assert not list(Path(tmp_path).glob("outputs/train/*/*/q_table.npz"))


def test_cli_refuses_a_checkpoint_from_another_config(tmp_path, library_file):
    first = cli([f"library={library_file}", *SHORT, f"output={tmp_path / 'a'}"], tmp_path)
    assert first.returncode == 0, first.stderr
    checkpoint = tmp_path / "a" / "checkpoint.npz"
    again = cli([f"library={library_file}", *SHORT, "learner=q_learning",
                 f"training.resume={checkpoint}", f"output={tmp_path / 'a'}"], tmp_path)  # fmt: skip
    assert again.returncode == 2
    assert "another configuration (differs in: learner)" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    # Hydra's bookkeeping goes into output=, one .hydra/<date>_<time>/ per run; the refused
    # run's is gone, the first run's config is kept, and no stray outputs/train/ folder is made
    (config,) = (tmp_path / "a" / ".hydra").glob("*/config.yaml")
    assert "monte_carlo" in config.read_text()
    assert not (tmp_path / "outputs").exists()


def test_cli_ctrl_c_saves_a_checkpoint_and_exits_cleanly(tmp_path, library_file):
    import signal
    import time

    out = tmp_path / "run"
    args = [f"library={library_file}", "simulator.end_m=150.0", "training.episodes=100000",
            "training.checkpoint_every=5", "training.path=generic", "training.progress=false",
            f"output={out}"]  # fmt: skip
    process = subprocess.Popen(
        [sys.executable, "-m", "macrolab.apps.train", *args],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as from a terminal
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "checkpoint.npz").exists():  # training runs
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "checkpoint saved to" in stderr and "training.resume=" in stderr
    assert (out / "checkpoint.npz").is_file()
    assert not list(out.glob(".*.tmp"))
