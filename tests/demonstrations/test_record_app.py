"""macrolab-record composed from configs as a user would call it, and its user errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException

from macrolab.apps.record import run
from macrolab.demonstrations.collect import collect_demonstrations
from macrolab.demonstrations.telemetry import export_telemetry
from macrolab.errors import ConfigError
from macrolab.generation.primitive_csv import read_primitive_csv


def _compose(*overrides: str):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose(config_name="record", overrides=list(overrides))


def test_default_config_is_the_paper_dataset_with_the_keyboard():
    cfg = _compose()
    assert cfg.demonstrator.name == "keyboard" and cfg.simulator.name == "track_driving"
    scripted = _compose("demonstrator=scripted")
    assert (scripted.demonstrator.races, scripted.demonstrator.laps) == (10, 2)
    assert scripted.segmentation.min_duration_ms == 60
    telemetry = _compose(
        "demonstrator=telemetry", "demonstrator.path=x.csv", "segmentation=telemetry"
    )
    assert telemetry.demonstrator.mapping.movements.steer.column == "SteeringAngle"


def test_record_scripted_one_race_writes_files_and_prints_the_summary(tmp_path, capsys):
    cfg = _compose("demonstrator=scripted", "demonstrator.races=1", "demonstrator.laps=1", "seed=3")
    run(cfg, tmp_path)
    out = capsys.readouterr().out
    assert "races: 1, laps completed: 1" in out
    assert "macro candidates per race at eps_duration_ms=1500" in out
    assert f"next: macrolab-generate input={tmp_path / 'primitives.csv'}" in out
    for name in ("demo.csv.gz", "primitives.csv", "demo_race0.png", "demo_summary.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_imported_telemetry_goes_the_same_way(tmp_path, one_lap_demo):
    mapping = _compose("demonstrator=telemetry", "demonstrator.path=x").demonstrator.mapping
    export = export_telemetry(one_lap_demo.demo, tmp_path / "export_60hz.csv", mapping)
    header = export.read_text().splitlines()[0]
    assert header == "Time,SteeringAngle,Throttle,Brake,Speed,Lap"
    cfg = _compose(
        "demonstrator=telemetry",
        f"demonstrator.path={export}",
        "segmentation=telemetry",
        f"output={tmp_path / 'imported'}",
        "figures=false",
    )
    run(cfg, None)
    imported = read_primitive_csv(tmp_path / "imported" / "primitives.csv")
    original = one_lap_demo.primitives
    total = original.duration_ms.sum()
    assert abs(int(imported.duration_ms.sum()) - int(total)) <= 40  # 60 Hz -> 20 ms ticks
    assert imported.duration_ms.max() <= 1500 and imported.duration_ms.min() >= 100

    # the same driving: mean inputs agree closely
    def mean(p):
        return (p.movements * p.duration_ms[:, None]).sum(0) / p.duration_ms.sum()

    np.testing.assert_allclose(mean(imported), mean(original), atol=0.02)


def test_config_mistakes_stop_with_the_key(tmp_path):
    with pytest.raises(ConfigError, match="demonstrator.skill"):
        run(_compose("demonstrator=scripted", "demonstrator.skill=1.5"), tmp_path)
    with pytest.raises(ConfigError, match="segmentation.min_duration_ms"):
        run(_compose("demonstrator=scripted", "segmentation.min_duration_ms=-5"), tmp_path)
    with pytest.raises(ConfigError, match="demonstrator.path"):
        collect_demonstrations(
            {"name": "track_driving"}, {"name": "file", "path": "???"}, None, 0, tmp_path
        )


def test_bad_demo_file_is_refused_in_one_line_and_nothing_is_written(tmp_path, one_lap_demo):
    lines = one_lap_demo.demo_path.read_bytes()
    import gzip

    text = gzip.decompress(lines).decode().splitlines()
    bad = tmp_path / "bad_demo.csv"
    bad.write_text("\n".join(text[: len(text) // 2]) + "\n")
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "macrolab.apps.record",
            "demonstrator=file",
            f"demonstrator.path={bad}",
            f"output={out}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 2
    message = result.stderr.strip()
    assert message.count("\n") == 0 and "Traceback" not in message
    assert message.startswith(f"error: {bad}, row ") and "file truncated?" in message
    assert not (out / "primitives.csv").exists() and not (out / "demo.csv.gz").exists()
    assert not (tmp_path / "outputs").exists()  # no run folder left behind for a user error


def test_a_demo_recorded_with_other_settings_is_never_replaced_silently(tmp_path, capsys):
    """Re-running into a folder holding another demonstration stops; resume=false replaces it."""
    from macrolab.errors import DataFileError

    one_lap = ("demonstrator=scripted", "demonstrator.races=1", "demonstrator.laps=1")
    run(_compose(*one_lap, "seed=3"), tmp_path)
    before = (tmp_path / "demo.csv.gz").read_bytes()
    with pytest.raises(DataFileError, match="recorded with other settings.*seed 3.*resume=false"):
        run(_compose(*one_lap, "seed=4"), tmp_path)
    assert (tmp_path / "demo.csv.gz").read_bytes() == before
    run(_compose(*one_lap, "seed=3"), tmp_path)  # the same settings resume
    assert "resumed: 1 races" in capsys.readouterr().out
    run(_compose(*one_lap, "seed=4", "resume=false"), tmp_path)
    assert (tmp_path / "demo.csv.gz").read_bytes() != before
    # resume's schema (config.RecordSchema: a bool) refuses "maybe" while Hydra composes
    with pytest.raises(ConfigCompositionException, match="resume=maybe"):
        _compose(*one_lap, "resume=maybe")


def test_file_demonstrator_names_an_unknown_demo_version(tmp_path, one_lap_demo):
    import gzip

    from macrolab.errors import DataFileError

    text = gzip.decompress(one_lap_demo.demo_path.read_bytes()).decode()
    newer = tmp_path / "newer.csv"
    newer.write_text(text.replace("# macrolab-demo 1", "# macrolab-demo 9", 1))
    with pytest.raises(DataFileError, match=r"row 1: demo format version '9'; this macrolab reads"):
        collect_demonstrations(
            {"name": "track_driving"},
            {"name": "file", "path": str(newer)},
            None,
            0,
            tmp_path / "out",
        )
    # the same file re-run into the same folder resumes instead of refusing
    cfg = _compose("demonstrator=file", f"demonstrator.path={one_lap_demo.demo_path}")
    run(cfg, tmp_path / "again")
    run(cfg, tmp_path / "again")


def test_summary_figure_numbers_races_with_whole_ticks(one_lap_demo):
    import matplotlib.pyplot as plt

    from macrolab.demonstrations.figures import plot_summary

    figure = plot_summary(
        one_lap_demo.primitives, [race.lap_times_s for race in one_lap_demo.demo.races]
    )
    ticks = figure.axes[0].get_xticks()
    plt.close(figure)
    assert len(ticks) and np.all(ticks == np.round(ticks)), ticks


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("simulator.laps=0", "simulator.laps must be a whole number >= 1"),
        ("simulator.section=nope", "no section 'nope'"),
        ("simulator.start_m=5000", "start_m 5000.0 m is past the end"),
    ],
)
def test_simulator_keys_the_demonstrator_sets_aside_are_still_checked(tmp_path, override, message):
    from macrolab.errors import MacrolabError

    with pytest.raises(MacrolabError, match=message):
        run(_compose("demonstrator=scripted", "demonstrator.races=1", override), tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("with_output", [True, False], ids=["output", "timestamped-folder"])
def test_ctrl_c_keeps_the_finished_races_in_one_line_and_says_how_to_resume(tmp_path, with_output):
    import os
    import signal
    import time

    out = tmp_path / "out"
    command = [
        sys.executable, "-m", "macrolab.apps.record", "demonstrator=scripted",
        "demonstrator.races=30", "demonstrator.laps=1", "figures=false",
    ]  # fmt: skip
    if with_output:
        command.append(f"output={out}")
    env = dict(os.environ, MPLBACKEND="Agg", SDL_VIDEODRIVER="dummy")
    process = subprocess.Popen(
        command,
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a suite started in the background inherits an ignored SIGINT; a terminal's is default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while process.poll() is None:
        if not with_output:  # the run's own timestamped folder
            found = list((tmp_path / "outputs" / "record").glob("*/*/demo.csv.gz"))
            out = found[0].parent if found else out
        if (out / "demo.csv.gz").exists():
            break
        assert time.monotonic() < deadline, "no race finished in 120 s"
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err[-2000:]
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and f"finished races kept in {out}" in last, err
    resume = "the same command resumes" if with_output else f"add output={out} to the same command"
    assert resume in last, last
    assert "Traceback" not in err
    kept = int(last.split()[1])
    assert kept >= 1
    from macrolab.demonstrations.demofile import load_demo

    assert len(load_demo(out / "demo.csv.gz").races) == kept
