"""The primitive-action CSV: the file a person writes by hand or a recorder exports.

One row per primitive action (the paper's Eq. 1), a header naming the columns::

    race,steer,accel,brake,duration_ms
    0,0.0,0.6,0.0,480
    0,0.2,0.6,0.0,220
    1,-0.1,0.0,0.4,160

- Columns are found by header name, in any order; the header must name ``race``,
  ``duration_ms`` and every movement (by default ``steer``, ``accel``, ``brake``). Other columns
  (a timestamp, a comment) are ignored.
- ``race``: a whole number 0..2,147,483,647 (int32) naming the demonstration run. Rows of one
  race are contiguous and races appear in increasing order (candidates never span two races).
- Movements in normalised units (0 = no input), inside :data:`macrolab.units.MOVEMENT_RANGES`
  for names listed there; finite numbers for any other movement name.
- ``duration_ms``: whole milliseconds > 0 (``480`` or ``480.0``).
- UTF-8 with or without a byte-order mark, LF or CRLF line ends, blank lines ignored.

Row numbers in error messages are file line numbers (the header is row 1), as an editor or a
spreadsheet shows them. Any problem raises :class:`~macrolab.errors.DataFileError` naming the
file, the row and what was expected.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from macrolab.errors import DataFileError
from macrolab.files import atomic_write_text
from macrolab.primitives import Primitives
from macrolab.units import DRIVING_MOVEMENTS, MOVEMENT_RANGES

RACE_COLUMN = "race"
DURATION_COLUMN = "duration_ms"


def read_primitive_csv(
    path: str | os.PathLike[str], movement_names: Sequence[str] = DRIVING_MOVEMENTS
) -> Primitives:
    """Read and validate a primitive-action CSV.

    Args:
        path: the CSV file.
        movement_names: the movement columns to read, in the order they are stored.

    Raises:
        DataFileError: the file is missing, not text, empty, lacks a column, or a row is bad.
    """
    path = Path(path)
    names = tuple(movement_names)
    fast = _read_fast(path, names)
    if fast is not None:
        return fast
    rows, header, line_numbers = _read_rows(path)
    columns = _column_indices(path, header, names)
    if not rows:
        raise DataFileError(path, "has a header but no primitive rows")

    n = len(rows)
    width = len(header)
    for row, line in zip(rows, line_numbers, strict=True):
        if len(row) != width:
            raise DataFileError(path, f"has {len(row)} fields, the header has {width}", row=line)

    race = _integer_column(path, rows, line_numbers, columns[RACE_COLUMN], RACE_COLUMN)
    duration = _integer_column(path, rows, line_numbers, columns[DURATION_COLUMN], DURATION_COLUMN)
    movements = np.empty((n, len(names)), np.float32)
    for j, name in enumerate(names):
        movements[:, j] = _movement_column(path, rows, line_numbers, columns[name], name)

    bad = np.flatnonzero(race < 0)
    if bad.size:
        raise DataFileError(
            path, f"race must be a whole number >= 0, got {race[bad[0]]}", row=line_numbers[bad[0]]
        )
    bad = np.flatnonzero(race > np.iinfo(np.int32).max)
    if bad.size:  # stored as int32: a larger id would wrap to another race's (or a negative) id
        raise DataFileError(
            path,
            f"race {rows[bad[0]][columns[RACE_COLUMN]].strip()} is too large "
            f"(race ids are whole numbers 0..{np.iinfo(np.int32).max})",
            row=line_numbers[bad[0]],
        )
    bad = np.flatnonzero(duration <= 0)
    if bad.size:
        raise DataFileError(
            path,
            f"duration_ms must be > 0, got {duration[bad[0]]}",
            row=line_numbers[bad[0]],
        )
    if duration.max() > np.iinfo(np.int32).max:
        i = int(np.argmax(duration))
        raise DataFileError(path, f"duration_ms {duration[i]} is too large", row=line_numbers[i])
    _check_races_contiguous(path, race, line_numbers)
    return Primitives.from_arrays(movements, duration, race.astype(np.int32), names)


def write_primitive_csv(path: str | os.PathLike[str], primitives: Primitives) -> None:
    """Write ``primitives`` as a primitive-action CSV, atomically (temp file, then rename)."""
    path = Path(path)
    header = [RACE_COLUMN, *primitives.movement_names, DURATION_COLUMN]
    # numpy's str() of float32 is the shortest text that reads back to the same float32.
    movement_text = primitives.movements.astype(np.float32).astype(str)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for race, moves, duration in zip(
        primitives.race.tolist(),
        movement_text.tolist(),
        primitives.duration_ms.tolist(),
        strict=True,
    ):
        writer.writerow([race, *moves, duration])
    atomic_write_text(path, buffer.getvalue())


def _read_fast(path: Path, names: tuple[str, ...]) -> Primitives | None:
    """The common case in C (``numpy.loadtxt``): a plain all-numeric file whose every value
    passes the checks; None otherwise, and :func:`read_primitive_csv` reads the file again
    row by row, to name the first bad row (or returns what this would have).

    Plain means: UTF-8, the header on the first line, no quotes, no ``_`` (Python's float()
    reads ``1_000``; a CSV number has none), every column numeric. A file that is not plain
    or holds a bad value costs this attempt (a fraction of the row-by-row read) on top.
    """
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None
    first, _, body = text.partition("\n")
    header = [field.strip() for field in first.split(",")]
    wanted = (RACE_COLUMN, *names, DURATION_COLUMN)
    if '"' in text or "_" in body or "\x00" in text or len(set(header)) != len(header):
        return None
    if not set(wanted) <= set(header) or not body.strip():
        return None
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", comments=None, ndmin=2)
    except ValueError:
        return None
    if table.shape[0] == 0 or table.shape[1] != len(header) or not np.isfinite(table).all():
        return None
    column = {name: table[:, header.index(name)] for name in wanted}
    race, duration = column[RACE_COLUMN], column[DURATION_COLUMN]
    movements = np.column_stack([column[name] for name in names])
    whole = (race == np.floor(race)).all() and (duration == np.floor(duration)).all()
    int32_max = np.iinfo(np.int32).max
    if not (whole and (race >= 0).all() and (race <= int32_max).all()):
        return None
    if not ((duration > 0).all() and (duration <= int32_max).all()) or (np.diff(race) < 0).any():
        return None
    for j, name in enumerate(names):
        low, high = MOVEMENT_RANGES.get(name, (-np.finfo(np.float32).max, np.finfo(np.float32).max))
        if ((movements[:, j] < low) | (movements[:, j] > high)).any():
            return None
    return Primitives.from_arrays(
        movements.astype(np.float32), duration.astype(np.int64), race.astype(np.int32), names
    )


def _read_rows(path: Path) -> tuple[list[list[str]], list[str], list[int]]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataFileError(path, "no such file") from None
    except IsADirectoryError:
        raise DataFileError(path, "is a folder, expected a primitive-action CSV file") from None
    except OSError as error:
        raise DataFileError(path, f"cannot be read: {error.strerror}") from None
    if not raw.strip():
        raise DataFileError(
            path, "is empty; expected a header naming race, the movements and duration_ms"
        )
    if raw[:2] == b"\x1f\x8b":  # gzip: most likely a demonstration's tick log
        raise DataFileError(
            path,
            "is gzip-compressed, not a primitive-action CSV (a demo.csv.gz? its folder has the "
            "primitives.csv segmented from it)",
        )
    if b"\x00" in raw:
        raise DataFileError(path, "is binary, not a text CSV file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataFileError(
            path, f"is not UTF-8 text (byte {error.start}); expected a text CSV file"
        ) from None
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    header: list[str] | None = None
    rows: list[list[str]] = []
    line_numbers: list[int] = []
    try:
        for fields in reader:
            if not fields or all(not field.strip() for field in fields):
                continue
            if header is None:
                header = [field.strip() for field in fields]
                continue
            rows.append([field.strip() for field in fields])
            line_numbers.append(reader.line_num)
    except csv.Error as error:
        raise DataFileError(
            path, f"is not a valid CSV file ({error})", row=reader.line_num
        ) from None
    if header is None:
        raise DataFileError(
            path, "is empty; expected a header naming race, the movements and duration_ms"
        )
    return rows, header, line_numbers


def _column_indices(path: Path, header: list[str], names: tuple[str, ...]) -> dict[str, int]:
    seen: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in seen and name:
            raise DataFileError(path, f"column {name!r} appears twice in the header", row=1)
        seen[name] = i
    wanted = (RACE_COLUMN, *names, DURATION_COLUMN)
    for name in wanted:
        if name not in seen:
            shown = ", ".join(repr(h) for h in header[:12])
            raise DataFileError(
                path,
                f"missing column {name!r}; the header must name {', '.join(wanted)} "
                f"(found {shown})",
                row=1,
            )
    return {name: seen[name] for name in wanted}


def _column_values(
    path: Path, rows: list[list[str]], lines: list[int], column: int, name: str
) -> np.ndarray:
    """One column as float64, with the first unreadable cell reported by row."""
    cells = [row[column] for row in rows]
    # Python's float() accepts digit-group underscores ('1_000'); a CSV number has none.
    for cell, line in zip(cells, lines, strict=True):
        if "_" in cell:
            raise DataFileError(path, f"{name} is {cell!r}, expected a number", row=line)
    try:
        values = np.array(cells, dtype=np.float64)
    except ValueError:
        for cell, line in zip(cells, lines, strict=True):
            try:
                float(cell)
            except ValueError:
                shown = repr(cell) if cell else "empty"
                raise DataFileError(
                    path, f"{name} is {shown}, expected a number", row=line
                ) from None
        raise
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise DataFileError(path, f"{name} is {cells[i]!r}, expected a finite number", row=lines[i])
    return values


def _integer_column(
    path: Path, rows: list[list[str]], lines: list[int], column: int, name: str
) -> np.ndarray:
    values = _column_values(path, rows, lines, column, name)
    bad = np.flatnonzero(values != np.floor(values))
    if bad.size:
        i = int(bad[0])
        raise DataFileError(
            path, f"{name} is {rows[i][column]!r}, expected a whole number", row=lines[i]
        )
    if np.abs(values).max() >= 2.0**62:
        i = int(np.argmax(np.abs(values)))
        raise DataFileError(path, f"{name} {rows[i][column]!r} is too large", row=lines[i])
    return values.astype(np.int64)


def _movement_column(
    path: Path, rows: list[list[str]], lines: list[int], column: int, name: str
) -> np.ndarray:
    values = _column_values(path, rows, lines, column, name)
    if name in MOVEMENT_RANGES:
        low, high = MOVEMENT_RANGES[name]
        bad = np.flatnonzero((values < low) | (values > high))
        if bad.size:
            i = int(bad[0])
            raise DataFileError(
                path,
                f"{name} {rows[i][column]} is outside its range [{_num(low)}, {_num(high)}]",
                row=lines[i],
            )
    elif np.abs(values).max() > np.finfo(np.float32).max:
        i = int(np.argmax(np.abs(values)))
        raise DataFileError(path, f"{name} {rows[i][column]} is too large", row=lines[i])
    return values


def _check_races_contiguous(path: Path, race: np.ndarray, lines: list[int]) -> None:
    backwards = np.flatnonzero(np.diff(race) < 0)
    if backwards.size:
        i = int(backwards[0]) + 1
        earlier = "appears again" if race[i] in race[:i] else "comes"
        raise DataFileError(
            path,
            f"race {race[i]} {earlier} after race {race[i - 1]}; rows of one race must be "
            "contiguous and races in increasing order",
            row=lines[i],
        )


def _num(value: float) -> str:
    return str(int(value)) if math.isclose(value, round(value)) else str(value)
