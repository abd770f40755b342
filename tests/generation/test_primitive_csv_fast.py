"""The primitive CSV's numpy fast path reads exactly what the row-by-row reader reads, and
leaves every unusual or bad file to it (so its one-line messages are unchanged)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from macrolab import primitive_csv
from macrolab.errors import DataFileError
from macrolab.generation.synthetic import synthetic_driving_primitives
from macrolab.primitive_csv import _read_fast, read_primitive_csv, write_primitive_csv

NAMES = ("steer", "accel", "brake")


def _row_by_row(path: Path, monkeypatch: pytest.MonkeyPatch, names=NAMES):
    with monkeypatch.context() as patch:
        patch.setattr(primitive_csv, "_read_fast", lambda *args: None)
        return read_primitive_csv(path, names)


def _same(a, b) -> None:
    assert a.movement_names == b.movement_names
    for field in ("movements", "duration_ms", "race"):
        x, y = getattr(a, field), getattr(b, field)
        assert x.dtype == y.dtype and np.array_equal(x, y), field


def test_a_written_file_takes_the_fast_path_and_reads_the_same(tmp_path, monkeypatch):
    path = tmp_path / "races.csv"
    write_primitive_csv(path, synthetic_driving_primitives(n_races=3, seed=1))
    fast = _read_fast(path, NAMES)
    assert fast is not None
    _same(fast, _row_by_row(path, monkeypatch))
    _same(read_primitive_csv(path), fast)


PLAIN = {
    "crlf_and_bom": "\ufeffrace,steer,accel,brake,duration_ms\r\n0,0.1,0.5,0,480\r\n1,-0.2,0,0.3,160\r\n",
    "spaces_blank_lines_floats": "race, steer ,accel,brake,duration_ms\n0, 0.25,0.5,0,480.0\n\n0,1e-1,0,0,20\n",
    "other_order_extra_column": "duration_ms,brake,race,t,accel,steer\n480,0,0,12.5,0.5,0.1\n",
}


@pytest.mark.parametrize("name", sorted(PLAIN))
def test_plain_variants_read_the_same_either_way(tmp_path, monkeypatch, name):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(PLAIN[name].encode("utf-8"))
    fast = _read_fast(path, NAMES)
    assert fast is not None
    _same(fast, _row_by_row(path, monkeypatch))


BAD = {
    "quoted": 'race,steer,accel,brake,duration_ms\n0,"0.1",0.5,0,480\n',
    "underscore": "race,steer,accel,brake,duration_ms\n0,0.1,0.5,0,1_000\n",
    "text_column": "race,steer,accel,brake,duration_ms,note\n0,0.1,0.5,0,480,slow\n",
    "ragged": "race,steer,accel,brake,duration_ms\n0,0.1,0.5,0,480,7\n",
    "empty_cell": "race,steer,accel,brake,duration_ms\n0,,0.5,0,480\n",
    "nan": "race,steer,accel,brake,duration_ms\n0,nan,0.5,0,480\n",
    "fractional_duration": "race,steer,accel,brake,duration_ms\n0,0.1,0.5,0,480.5\n",
    "zero_duration": "race,steer,accel,brake,duration_ms\n0,0.1,0.5,0,0\n",
    "negative_race": "race,steer,accel,brake,duration_ms\n-1,0.1,0.5,0,480\n",
    "race_too_large": "race,steer,accel,brake,duration_ms\n2147483648,0.1,0.5,0,480\n",
    "races_backwards": "race,steer,accel,brake,duration_ms\n1,0.1,0.5,0,480\n0,0.1,0.5,0,480\n",
    "steer_out_of_range": "race,steer,accel,brake,duration_ms\n0,1.5,0.5,0,480\n",
    "missing_column": "race,steer,accel,duration_ms\n0,0.1,0.5,480\n",
    "header_only": "race,steer,accel,brake,duration_ms\n",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_unusual_or_bad_files_are_left_to_the_row_by_row_reader(tmp_path, monkeypatch, name):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(BAD[name].encode("utf-8"))
    assert _read_fast(path, NAMES) is None
    if name in ("quoted", "text_column"):  # valid CSV, just not plain: read row by row
        _same(read_primitive_csv(path), _row_by_row(path, monkeypatch))
        return
    with pytest.raises(DataFileError) as fast_path_on:
        read_primitive_csv(path)
    with pytest.raises(DataFileError) as row_by_row:
        _row_by_row(path, monkeypatch)
    assert str(fast_path_on.value) == str(row_by_row.value)
