"""Demo files: round trip, and every kind of bad file refused with one line naming file and row."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from macrolab.demonstrations.demofile import DemoSet, load_demo
from macrolab.demonstrations.recording import RaceLog
from macrolab.errors import DataFileError


def _race(n: int, seed: int) -> RaceLog:
    rng = np.random.default_rng(seed)
    movements = np.column_stack(
        [rng.integers(-10, 11, n) / 10, rng.integers(0, 51, n) / 50, rng.integers(0, 51, n) / 50]
    ).astype(np.float32)
    distance = np.cumsum(rng.uniform(0.2, 0.8, n))
    return RaceLog(
        t_ms=np.arange(n, dtype=np.int64) * 20,
        movements=movements,
        states={
            "x": rng.normal(size=n),
            "y": rng.normal(size=n),
            "progress_m": distance % 50.0,
            "distance_m": distance,
            "lateral_m": rng.normal(size=n),
            "speed_mps": rng.uniform(0, 40, n),
        },
        lap=(distance // 50.0).astype(np.int32),
        start={"x": 0.0, "y": 0.0, "progress_m": 0.0, "distance_m": 0.0},
        lap_times_s=[1.5],
        finished=True,
    )


@pytest.fixture
def demo() -> DemoSet:
    meta = {
        "simulator": {"name": "track_driving"},
        "track": "e_track_5",
        "track_length_m": 50.0,
        "seed": 7,
        "demonstrator": {"name": "scripted"},
    }
    return DemoSet([_race(120, 0), _race(80, 1)], meta)


@pytest.mark.parametrize("name", ["demo.csv", "demo.csv.gz"])
def test_round_trip(tmp_path, demo, name):
    path = demo.save(tmp_path / name)
    loaded = load_demo(path)
    assert len(loaded.races) == 2
    for a, b in zip(demo.races, loaded.races, strict=True):
        np.testing.assert_array_equal(a.movements, b.movements)
        np.testing.assert_array_equal(a.t_ms, b.t_ms)
        np.testing.assert_allclose(a.distance_m, b.distance_m, atol=1e-6)
        np.testing.assert_array_equal(a.lap, b.lap)
        assert b.lap_times_s == [1.5] and b.finished
    for key in ("simulator", "track", "dt_ms", "demonstrator", "seed"):
        assert loaded.metadata[key] == ({**demo.metadata, "dt_ms": 20})[key]
    np.testing.assert_allclose(loaded.section_times(10, 30), demo.section_times(10, 30))
    assert not list(tmp_path.glob(".*tmp"))


def _rewrite(tmp_path, demo, edit):
    path = demo.save(tmp_path / "demo.csv")
    lines = path.read_text().splitlines()
    edit(lines)
    path.write_text("\n".join(lines) + "\n")
    return path


def _set(lines, row, column, value):
    header = lines[2].split(",")
    fields = lines[row - 1].split(",")
    fields[header.index(column)] = value
    lines[row - 1] = ",".join(fields)


@pytest.mark.parametrize(
    ("edit", "row", "message"),
    [
        (
            lambda ls: ls.__delitem__(slice(60, None)),
            60,
            "race 0 has 57 ticks, the metadata says 120 (file truncated?)",
        ),
        (lambda ls: ls.__setitem__(-1, ls[-1][:9]), 203, "(truncated?)"),
        (lambda ls: ls.__delitem__(slice(150, None)), 150, "race 1 has 27 ticks"),
        (lambda ls: ls.__delitem__(slice(123, None)), 123, "2 races but the file holds 1"),
        (
            lambda ls: _set(ls, 10, "steer", "nan"),
            10,
            "column 'steer': 'nan' is not a finite number",
        ),
        (lambda ls: _set(ls, 11, "x", "inf"), 11, "column 'x': 'inf' is not a finite number"),
        (lambda ls: _set(ls, 12, "accel", "full"), 12, "column 'accel': 'full' is not a number"),
        (lambda ls: _set(ls, 13, "brake", "1.5"), 13, "outside its range"),
        (lambda ls: _set(ls, 20, "t_ms", "280"), 20, "time goes backwards: t_ms 280 after 300"),
        (
            lambda ls: _set(ls, 20, "t_ms", "345"),
            20,
            "tick of 45 ms (t_ms 300 -> 345), expected dt_ms = 20",
        ),
        (lambda ls: _set(ls, 4, "t_ms", "20"), 4, "race 0 starts at t_ms 20"),
        (lambda ls: _set(ls, 130, "race", "3"), 130, "race 3 where race 2 was expected"),
        (lambda ls: ls.__setitem__(2, ls[2].replace("brake", "brak")), 3, "missing column 'brake'"),
        (lambda ls: ls.__setitem__(1, "# {not json"), 2, "metadata is not valid JSON"),
        (lambda ls: ls.__setitem__(0, "race,steer"), 1, "not a macrolab demo file"),
        (lambda ls: ls.__setitem__(0, "# macrolab-demo 9"), 1, "version '9'"),
    ],
    ids=[
        "truncated-at-row",
        "truncated-mid-row",
        "truncated-second-race",
        "race-missing",
        "nan",
        "inf",
        "text",
        "out-of-range",
        "time-backwards",
        "tick-not-dt",
        "race-not-at-zero",
        "race-ids",
        "missing-column",
        "bad-metadata",
        "not-a-demo",
        "future-version",
    ],
)
def test_bad_files_are_refused_with_file_row_and_problem(tmp_path, demo, edit, row, message):
    path = _rewrite(tmp_path, demo, edit)
    with pytest.raises(DataFileError) as caught:
        load_demo(path)
    text = str(caught.value)
    assert text.startswith(f"{path}, row {row}: "), text
    assert message in text
    assert "\n" not in text


def test_binary_and_damaged_gzip_and_missing_files(tmp_path, demo):
    garbage = tmp_path / "garbage.csv"
    garbage.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(DataFileError, match="not UTF-8|not a macrolab demo file"):
        load_demo(garbage)
    good = demo.save(tmp_path / "demo.csv.gz")
    damaged = tmp_path / "damaged.csv.gz"
    damaged.write_bytes(good.read_bytes()[:200])
    with pytest.raises(DataFileError, match="damaged or truncated"):
        load_demo(damaged)
    with pytest.raises(DataFileError, match="no such demo file"):
        load_demo(tmp_path / "absent.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(DataFileError, match="not a macrolab demo file"):
        load_demo(empty)
    assert gzip.decompress(good.read_bytes()).startswith(b"# macrolab-demo 1\n")
