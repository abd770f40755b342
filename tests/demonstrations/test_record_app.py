"""macrolab-record composed from configs as a user would call it, and its user errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_module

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
