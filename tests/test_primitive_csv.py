"""The primitive-action CSV: accepted variants and every bad file of issue 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from macrolab.errors import DataFileError
from macrolab.generation.synthetic import synthetic_driving_primitives
from macrolab.primitive_csv import read_primitive_csv, write_primitive_csv

GOOD = "race,steer,accel,brake,duration_ms\n0,0.1,0.5,0,480\n0,-0.3,0,0.25,220\n1,0,1,0,1500\n"


def write(tmp_path: Path, text: str | bytes, name: str = "p.csv") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8", newline="")
    return path


def test_reads_rows_into_struct_of_arrays(tmp_path):
    p = read_primitive_csv(write(tmp_path, GOOD))
    assert p.movement_names == ("steer", "accel", "brake")
    assert p.movements.dtype == np.float32 and p.movements.shape == (3, 3)
    np.testing.assert_array_equal(p.duration_ms, [480, 220, 1500])
    np.testing.assert_array_equal(p.race, [0, 0, 1])
    np.testing.assert_allclose(p.movements[1], [-0.3, 0, 0.25], rtol=1e-6)


@pytest.mark.parametrize(
    "variant",
    [
        "\ufeff" + GOOD,  # BOM
        GOOD.replace("\n", "\r\n"),  # CRLF
        "duration_ms,brake,race,accel,steer\n480,0,0,0.5,0.1\n220,0.25,0,0,-0.3\n1500,0,1,1,0\n",
        "t_s,race,steer,accel,brake,duration_ms,note\n0,0,0.1,0.5,0,480,a\n"
        "0.48,0,-0.3,0,0.25,220,b\n0.7,1,0,1,0,1500.0,c\n",
        "\n" + GOOD.replace("\n", "\n\n") + "\n\n",  # blank lines
        "race, steer, accel, brake, duration_ms\n0, 0.1, 0.5, 0, 480\n0,-0.3,0,0.25,220\n1,0,1,0,1500\n",
    ],
    ids=["bom", "crlf", "column-order", "extra-columns", "blank-lines", "spaces"],
)
def test_accepted_variants_read_the_same(tmp_path, variant):
    expected = read_primitive_csv(write(tmp_path, GOOD, "good.csv"))
    got = read_primitive_csv(write(tmp_path, variant.encode("utf-8")))
    np.testing.assert_array_equal(got.movements, expected.movements)
    np.testing.assert_array_equal(got.duration_ms, expected.duration_ms)
    np.testing.assert_array_equal(got.race, expected.race)


def test_write_then_read_round_trips_exactly(tmp_path):
    primitives = synthetic_driving_primitives(n_races=3, seed=4)
    path = tmp_path / "out" / "primitives.csv"
    write_primitive_csv(path, primitives)
    back = read_primitive_csv(path)
    np.testing.assert_array_equal(back.movements, primitives.movements)
    np.testing.assert_array_equal(back.duration_ms, primitives.duration_ms)
    np.testing.assert_array_equal(back.race, primitives.race)
    assert [p.name for p in path.parent.iterdir()] == ["primitives.csv"]  # no temp file left


HEADER = "race,steer,accel,brake,duration_ms\n"
BAD_FILES = {
    "empty": ("", None, "empty"),
    "whitespace-only": ("\n  \n", None, "empty"),
    "header-only": (HEADER, None, "no primitive rows"),
    "missing-column": ("race,steer,accel,duration_ms\n0,0,0,100\n", 1, "missing column 'brake'"),
    "short-row": (HEADER + "0,0,0,0,100\n0,0,0,100\n", 3, "has 4 fields, the header has 5"),
    "long-row": (HEADER + "0,0,0,0,100,7\n", 2, "has 6 fields"),
    "nan": (HEADER + "0,0,0,0,100\n0,nan,0,0,100\n", 3, "steer is 'nan', expected a finite"),
    "inf": (HEADER + "0,0,inf,0,100\n", 2, "accel is 'inf', expected a finite"),
    "text": (HEADER + "0,0,0,0,100\n0,0,0,lots,100\n", 3, "brake is 'lots', expected a number"),
    "empty-cell": (HEADER + "0,,0,0,100\n", 2, "steer is empty, expected a number"),
    "zero-duration": (HEADER + "0,0,0,0,100\n0,0,0,0,0\n", 3, "duration_ms must be > 0, got 0"),
    "negative-duration": (HEADER + "0,0,0,0,-20\n", 2, "duration_ms must be > 0, got -20"),
    "fractional-duration": (HEADER + "0,0,0,0,10.5\n", 2, "expected a whole number"),
    "steer-out-of-range": (HEADER + "0,1.5,0,0,100\n", 2, "steer 1.5 is outside its range [-1, 1]"),
    "brake-negative": (HEADER + "0,0,0,-0.1,100\n", 2, "brake -0.1 is outside its range [0, 1]"),
    "race-text": (HEADER + "first,0,0,0,100\n", 2, "race is 'first', expected a number"),
    "race-not-contiguous": (
        HEADER + "0,0,0,0,100\n1,0,0,0,100\n0,0,0,0,100\n",
        4,
        "race 0 appears again after race 1",
    ),
    "digit-underscore": (
        HEADER + "0,0,0,0,1_000\n",
        2,
        "duration_ms is '1_000', expected a number",
    ),
    "duplicate-column": ("race,steer,steer,accel,brake,duration_ms\n", 1, "appears twice"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES), ids=sorted(BAD_FILES))
def test_bad_file_names_file_row_and_problem(tmp_path, case):
    text, row, problem = BAD_FILES[case]
    path = write(tmp_path, text)
    with pytest.raises(DataFileError) as caught:
        read_primitive_csv(path)
    message = str(caught.value)
    assert message.startswith(str(path)), message
    assert problem in message, message
    assert caught.value.row == row, message
    assert "\n" not in message


@pytest.mark.parametrize(
    "content",
    [
        bytes(range(256)) * 4,
        b"\x89PNG\r\n\x1a\n" + bytes(200),
        "race,steer\n0,é\n".encode("latin-1"),
    ],
    ids=["random-bytes", "png", "latin-1"],
)
def test_binary_garbage_is_refused(tmp_path, content):
    path = write(tmp_path, content)
    with pytest.raises(DataFileError, match="binary|not UTF-8"):
        read_primitive_csv(path)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(DataFileError, match="no such file"):
        read_primitive_csv(tmp_path / "nope.csv")
    with pytest.raises(DataFileError, match="is a folder"):
        read_primitive_csv(tmp_path)


def test_other_movement_names(tmp_path):
    path = write(tmp_path, "race,jump,turn,duration_ms\n0,3.5,-7,40\n")
    p = read_primitive_csv(path, movement_names=("jump", "turn"))
    assert p.movement_names == ("jump", "turn")
    np.testing.assert_array_equal(p.movements, [[3.5, -7]])


def test_a_gzip_file_is_named_as_such(tmp_path):
    import gzip

    path = write(tmp_path, gzip.compress(b"race,steer,accel,brake,duration_ms\n0,0,1,0,100\n"))
    with pytest.raises(DataFileError, match="is gzip-compressed, not a primitive-action CSV"):
        read_primitive_csv(path)
