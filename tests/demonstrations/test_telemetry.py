"""Importing sim-racing telemetry: mapping, scaling, resampling to 20 ms ticks, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from macrolab.demonstrations.segmentation import SegmentationOptions, segment_races
from macrolab.demonstrations.telemetry import import_telemetry
from macrolab.errors import ConfigError, DataFileError

MAPPING = {
    "delimiter": ";",
    "skip_rows": 1,
    "skip_after_header": 1,
    "time": {"column": "Time", "unit": "s"},
    "lap_column": "Lap",
    "resample": "hold",
    "movements": {
        "steer": {"column": "SteeringAngle", "from": [450, -450]},
        "accel": {"column": "Throttle", "from": [0, 100]},
        "brake": {"column": "Brake", "from": [0, 100]},
    },
    "states": {"speed_mps": {"column": "Speed", "scale": 1 / 3.6}},
}

# (steer normalised, accel, brake, seconds): what the driver held
HOLDS = [(0.0, 1.0, 0.0, 1.5), (0.3, 0.6, 0.0, 0.5), (-0.2, 0.0, 0.8, 0.75), (0.1, 0.4, 0.0, 1.25)]


def _write(path, rows_edit=None, rate_hz=60.0):
    times = np.arange(0, sum(h[3] for h in HOLDS), 1 / rate_hz)
    ends = np.cumsum([h[3] for h in HOLDS])
    lines = [
        "Logger export v2 (banner line)",
        "Time;SteeringAngle;Throttle;Brake;Speed;Lap",
        "s;deg;%;%;km/h;",
    ]
    for t in times:
        k = int(np.searchsorted(ends, t + 1e-9, side="right"))
        steer, accel, brake, _ = HOLDS[k]
        lap = 1 if t >= 2.0 else 0
        lines.append(
            f"{t:.5f};{-450 * steer:.3f};{100 * accel:.2f};{100 * brake:.2f};{50 + 10 * t:.2f};{lap}"
        )
    if rows_edit:
        rows_edit(lines)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_60hz_export_is_mapped_scaled_resampled_and_segmented(tmp_path):
    demo = import_telemetry(_write(tmp_path / "t.csv"), MAPPING)
    (race,) = demo.races
    assert race.dt_ms == 20 and len(race) == 199  # 3.983 s of 60 Hz samples -> whole ticks
    assert demo.metadata["source_rate_hz"] == pytest.approx(60.0, rel=1e-3)
    primitives = segment_races(demo.races, SegmentationOptions.from_config({"min_duration_ms": 60}))
    expected = np.array([h[:3] for h in HOLDS])
    np.testing.assert_allclose(primitives.movements, expected, atol=1e-6)
    # the hold boundaries fall within one source sample (16.7 ms) of a tick
    np.testing.assert_allclose(primitives.duration_ms, [1500, 500, 760, 1220], atol=20)
    assert race.lap_times_s and race.lap_times_s[0] == pytest.approx(2.0, abs=1 / 60)
    np.testing.assert_allclose(
        race.speed_mps[:3], (50 + 10 * np.array([0.02, 0.04, 0.06])) / 3.6, atol=0.05
    )


@pytest.mark.parametrize(
    ("edit", "row", "message"),
    [
        (
            lambda ls: ls.__setitem__(1, ls[1].replace("Brake", "BrakePedal")),
            2,
            "missing column 'Brake'",
        ),
        (lambda ls: ls.__setitem__(9, ls[9].replace(";", ";abc", 1)), 10, "column 'SteeringAngle'"),
        (lambda ls: ls.__setitem__(12, "0.5;nan;1;0;1;0"), 13, "'nan' is not a finite number"),
        (lambda ls: ls.__setitem__(20, "0.01;0;1;0;1;0"), 21, "time goes backwards"),
        (lambda ls: ls.__setitem__(30, "0.5;0"), 31, "(truncated?)"),
    ],
    ids=["missing-column", "text", "nan", "time-backwards", "short-row"],
)
def test_bad_telemetry_files(tmp_path, edit, row, message):
    path = _write(tmp_path / "t.csv", edit)
    with pytest.raises(DataFileError) as caught:
        import_telemetry(path, MAPPING)
    assert str(caught.value).startswith(f"{path}, row {row}: ")
    assert message in str(caught.value)


def test_empty_and_missing_telemetry(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(DataFileError, match="empty"):
        import_telemetry(empty, MAPPING)
    with pytest.raises(DataFileError, match="no such telemetry file"):
        import_telemetry(tmp_path / "absent.csv", MAPPING)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"time": {"column": "Time", "unit": "h"}}, "telemetry.time.unit"),
        ({"resample": "cubic"}, "telemetry.resample"),
        ({"movements": {"steer": "S", "accel": "A"}}, "no column given for movement 'brake'"),
        ({"movements": {**MAPPING["movements"], "clutch": "C"}}, "unknown movement 'clutch'"),
        ({"movements": {**MAPPING["movements"], "steer": {"column": "S", "from": [1, 1]}}}, "from"),
        ({"colums": {}}, "unknown key 'colums'"),
    ],
)
def test_bad_mappings_name_the_key(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        import_telemetry(_write(tmp_path / "t.csv"), {**MAPPING, **change})
