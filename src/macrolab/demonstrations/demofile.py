"""Demo files: recorded demonstrations (tick logs and their metadata), versioned and validated.

A demo file is UTF-8 text, gzip-compressed when its name ends in ``.gz``::

    # macrolab-demo 1
    # {"format": "macrolab-demo", "version": 1, "simulator": {...}, "track": "e_track_5", ...}
    race,t_ms,steer,accel,brake,x,y,progress_m,distance_m,lateral_m,speed_mps,lap
    0,0,0,1,0,0.42,0.0,0.42,0.42,0.0,1.04,0
    ...

Line 1 names the format and its version; line 2 is the metadata as one JSON object
(``simulator``, ``track``, ``track_length_m``, ``dt_ms``, ``demonstrator``, ``seed``,
``movement_names`` and one entry per race: ``n_ticks``, ``lap_times_s``, ``finished``,
``off_track``, ``start``); line 3 is the header; then one row per tick, races one after the
other (ids 0..R-1), ``t_ms`` = 0, dt, 2 dt, ... within each race. Movements are in normalised
units; the state columns are optional (telemetry may carry movements only) and, when present,
are the state at the end of the tick. See ``docs/demonstrations.md``.

Loading checks everything before returning anything: a bad file raises
:class:`~macrolab.errors.DataFileError` naming the file, the row (the line number in the file,
as an editor shows it) and the problem.
"""

from __future__ import annotations

import gzip
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.bounded import GZIP_ERRORS, TooLarge, gunzip, loads_json, read_bytes
from macrolab.demonstrations.recording import STATE_FIELDS, RaceLog
from macrolab.errors import DataFileError
from macrolab.files import atomic_write_bytes
from macrolab.units import DRIVING_MOVEMENTS, MOVEMENT_RANGES, TICK_MS

FORMAT = "macrolab-demo"
VERSION = 1
MAGIC = f"# {FORMAT} {VERSION}"


@dataclass
class DemoSet:
    """A demonstration: its races (tick logs) and where they came from.

    ``metadata`` holds at least ``simulator``, ``track``, ``track_length_m``, ``dt_ms``,
    ``demonstrator`` and ``seed`` (any of them may be None when unknown, e.g. for telemetry).
    """

    races: list[RaceLog]
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def movement_names(self) -> tuple[str, ...]:
        if self.races:
            return self.races[0].movement_names
        return tuple(self.metadata.get("movement_names", DRIVING_MOVEMENTS))

    @property
    def dt_ms(self) -> int:
        return int(self.metadata.get("dt_ms", TICK_MS))

    @property
    def track_length_m(self) -> float | None:
        value = self.metadata.get("track_length_m")
        return float(value) if value else None

    def lap_times_s(self) -> list[list[float]]:
        """Each race's lap times."""
        return [list(race.lap_times_s) for race in self.races]

    def section_times(self, start_m: float, end_m: float) -> np.ndarray:
        """Every passage of every race through the section ``start_m .. end_m`` (seconds).

        See :meth:`RaceLog.section_times`; needs the track length in the metadata.
        """
        length = self.track_length_m
        if not length:
            from macrolab.errors import MacrolabError

            raise MacrolabError("this demonstration has no track_length_m; cannot time sections")
        times = [race.section_times(start_m, end_m, length) for race in self.races]
        return np.concatenate(times) if times else np.zeros(0)

    def section_end_for(self, start_m: float, seconds: float) -> float:
        """Where a section from ``start_m`` ends if the demonstrator needs ``seconds`` for it.

        The median, over every passage of every race, of the distance driven in ``seconds``
        after crossing ``start_m``; returned as progress along the lap (m). This is how a
        section "that the demonstrator drives in about 15 s" (the paper's) is chosen.
        """
        length = self.track_length_m
        if not length:
            from macrolab.errors import MacrolabError

            raise MacrolabError("this demonstration has no track_length_m; cannot time sections")
        driven = np.concatenate(
            [race.distances_in(start_m, seconds, length) for race in self.races] or [np.zeros(0)]
        )
        if len(driven) == 0:
            from macrolab.errors import MacrolabError

            raise MacrolabError(
                f"no passage of the demonstration lasts {seconds:g} s from {start_m:g} m"
            )
        return float((start_m + np.median(driven)) % length)

    def save(self, path: str | Path) -> Path:
        """Write the demo file atomically (temp file in the same folder, then rename)."""
        return save_demo(self, path)

    @classmethod
    def load(cls, path: str | Path) -> DemoSet:
        """Read and validate a demo file (see :func:`load_demo`)."""
        return load_demo(path)


def _columns(demo: DemoSet) -> list[str]:
    states = [name for name in STATE_FIELDS if all(name in r.states for r in demo.races)]
    has_lap = bool(demo.races) and all(
        r.lap is not None and len(r.lap) == len(r) for r in demo.races
    )
    return ["race", "t_ms", *demo.movement_names, *states, *(["lap"] if has_lap else [])]


def _metadata(demo: DemoSet, columns: list[str]) -> dict[str, Any]:
    metadata = {
        "format": FORMAT,
        "version": VERSION,
        "simulator": None,
        "track": None,
        "track_length_m": None,
        "dt_ms": demo.dt_ms,
        "demonstrator": None,
        "seed": None,
    }
    metadata.update({k: v for k, v in demo.metadata.items() if k not in ("format", "version")})
    metadata["movement_names"] = list(demo.movement_names)
    metadata["races"] = [
        {
            "n_ticks": len(race),
            "lap_times_s": [float(t) for t in race.lap_times_s],
            "finished": bool(race.finished),
            "off_track": bool(race.off_track),
            "start": {k: float(v) for k, v in race.start.items() if k in columns},
        }
        for race in demo.races
    ]
    return metadata


def save_demo(demo: DemoSet, path: str | Path) -> Path:
    """Write ``demo`` to ``path`` (gzip if it ends in ``.gz``), atomically."""
    path = Path(path)
    for race in demo.races:
        if race.dt_ms != demo.dt_ms:
            raise ValueError(f"race with dt_ms={race.dt_ms} in a demo with dt_ms={demo.dt_ms}")
    columns = _columns(demo)
    metadata = _metadata(demo, columns)
    buffer = io.StringIO()
    buffer.write(MAGIC + "\n")
    buffer.write("# " + json.dumps(metadata, sort_keys=False, default=_json_default) + "\n")
    buffer.write(",".join(columns) + "\n")
    n_states = [c for c in columns if c in STATE_FIELDS]
    for race_id, race in enumerate(demo.races):
        table = [np.full(len(race), race_id, np.int64), race.t_ms.astype(np.int64)]
        table += [race.movements[:, j].astype(np.float64) for j in range(race.movements.shape[1])]
        table += [race.states[name] for name in n_states]
        if "lap" in columns:
            table.append(race.lap.astype(np.int64))
        formats = ["%d", "%d"] + ["%.9g"] * race.movements.shape[1] + ["%.6f"] * len(n_states)
        formats += ["%d"] if "lap" in columns else []
        if len(race):
            np.savetxt(buffer, np.column_stack(table), fmt=formats, delimiter=",")
    data = buffer.getvalue().encode("utf-8")
    if path.suffix == ".gz":
        data = gzip.compress(data, compresslevel=6, mtime=0)
    return atomic_write_bytes(path, lambda out: out.write(data))


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return str(value)


def _read_text(path: Path) -> str:
    """The file's text, gunzipped if it is gzip, within :mod:`macrolab.bounded`'s size cap."""

    try:
        raw = read_bytes(path)
    except FileNotFoundError:
        raise DataFileError(path, "no such demo file") from None
    except IsADirectoryError:
        raise DataFileError(path, "is a folder, expected a demo file") from None
    except TooLarge as error:
        raise DataFileError(path, f"{error}; expected a demo file") from None
    except OSError as error:
        raise DataFileError(path, f"cannot read: {error.strerror or error}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gunzip(raw)
        except TooLarge as error:
            raise DataFileError(path, f"gzip data {error}") from None
        except GZIP_ERRORS as error:
            raise DataFileError(path, f"gzip data is damaged or truncated ({error})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataFileError(
            path, f"not a text demo file (byte {error.start} is not UTF-8)"
        ) from None


def load_demo(path: str | Path) -> DemoSet:
    """Read a demo file, checking it fully first; raise :class:`DataFileError` on any problem."""
    path = Path(path)
    text = _read_text(path)
    lines = text.splitlines()
    if not lines or lines[0].strip() != MAGIC:
        first = lines[0].strip()[:40] if lines else ""
        if first.startswith(f"# {FORMAT} "):
            version = first.split()[-1]
            raise DataFileError(
                path,
                f"demo format version {version!r}; this macrolab reads version {VERSION}",
                row=1,
            )
        raise DataFileError(
            path, f"not a macrolab demo file: line 1 should be {MAGIC!r}, found {first!r}", row=1
        )
    if len(lines) < 3:
        raise DataFileError(path, "file ends before the metadata and header lines (truncated)")
    metadata = _parse_metadata(path, lines[1])
    movement_names = tuple(metadata["movement_names"])
    columns = [c.strip() for c in lines[2].split(",")]
    required = ["race", "t_ms", *movement_names]
    for name in required:
        if name not in columns:
            raise DataFileError(
                path, f"missing column {name!r} (header has: {', '.join(columns)})", row=3
            )
    unknown = [c for c in columns if c not in (*required, *STATE_FIELDS, "lap")]
    if unknown:
        raise DataFileError(path, f"unknown column {unknown[0]!r}", row=3)
    if len(set(columns)) != len(columns):
        raise DataFileError(path, "a column name appears twice in the header", row=3)

    data_lines = lines[3:]
    first_row = 4
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    table = _parse_table(path, data_lines, columns, first_row)
    return _build(path, metadata, columns, table, first_row, movement_names)


def _parse_metadata(path: Path, line: str) -> dict[str, Any]:
    if not line.startswith("#"):
        raise DataFileError(path, "line 2 should be '# {metadata as JSON}'", row=2)

    try:
        metadata = loads_json(line[1:])
    except TooLarge as error:
        raise DataFileError(path, f"metadata {error}", row=2) from None
    except json.JSONDecodeError as error:
        raise DataFileError(path, f"metadata is not valid JSON ({error.msg})", row=2) from None
    if not isinstance(metadata, dict):
        raise DataFileError(path, "metadata should be a JSON object", row=2)
    if metadata.get("version") != VERSION:
        raise DataFileError(
            path,
            f"demo format version {metadata.get('version')!r}; this macrolab reads version {VERSION}",
            row=2,
        )
    for key in ("dt_ms", "movement_names", "races"):
        if key not in metadata:
            raise DataFileError(path, f"metadata has no {key!r}", row=2)
    dt = metadata["dt_ms"]
    if isinstance(dt, bool) or not isinstance(dt, int) or not 0 < dt <= 60_000:
        raise DataFileError(
            path, f"metadata dt_ms must be a whole number of ms in 1..60000, got {dt!r}", row=2
        )
    names = metadata["movement_names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise DataFileError(path, "metadata movement_names must be a list of names", row=2)
    if len(set(names)) != len(names) or not all(names):
        raise DataFileError(path, "metadata movement_names must be distinct names", row=2)
    races = metadata["races"]
    if not isinstance(races, list) or not all(
        isinstance(r, dict)
        and isinstance(r.get("n_ticks"), int)
        and not isinstance(r.get("n_ticks"), bool)
        and r["n_ticks"] >= 0
        for r in races
    ):
        raise DataFileError(path, "metadata races must be a list of {n_ticks: int, ...}", row=2)
    for r, race in enumerate(races):
        _check_race_entry(path, r, race)
    length = metadata.get("track_length_m")
    if length is not None and not (_is_number(length) and 0 < length < 1e9):
        raise DataFileError(
            path, f"metadata track_length_m must be a number > 0 or null, got {length!r}", row=2
        )
    return metadata


def _is_number(value: Any) -> bool:
    """A finite int or float, not a bool (JSON's numbers, as a demo file's fields hold them)."""
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and abs(value) < 1e300
        and np.isfinite(float(value))
    )


def _check_race_entry(path: Path, r: int, race: dict[str, Any]) -> None:
    """One ``metadata.races[r]`` entry: the types that loading it relies on."""
    where = f"metadata races[{r}]"
    times = race.get("lap_times_s", [])
    if not isinstance(times, list) or not all(_is_number(t) for t in times):
        raise DataFileError(path, f"{where}.lap_times_s must be a list of numbers", row=2)
    start = race.get("start") or {}
    if not isinstance(start, dict) or not all(_is_number(v) for v in start.values()):
        raise DataFileError(path, f"{where}.start must map state names to numbers", row=2)
    for key in ("finished", "off_track"):
        if not isinstance(race.get(key, False), bool):
            raise DataFileError(path, f"{where}.{key} must be true or false", row=2)


def _parse_table(path: Path, lines: list[str], columns: list[str], first_row: int) -> np.ndarray:
    width = len(columns)
    rows = [line.split(",") for line in lines]
    for i, fields in enumerate(rows):
        if len(fields) != width:
            hint = " (truncated?)" if i == len(rows) - 1 and len(fields) < width else ""
            raise DataFileError(
                path, f"expected {width} fields, got {len(fields)}{hint}", row=first_row + i
            )
    try:
        table = np.array(rows, dtype=np.float64) if rows else np.zeros((0, width))
    except ValueError:
        for i, fields in enumerate(rows):
            for name, value in zip(columns, fields, strict=True):
                try:
                    float(value)
                except ValueError:
                    raise DataFileError(
                        path,
                        f"column {name!r}: {value.strip()!r} is not a number",
                        row=first_row + i,
                    ) from None
        raise
    bad = ~np.isfinite(table)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise DataFileError(
            path,
            f"column {columns[j]!r}: {rows[i][j].strip()!r} is not a finite number",
            row=first_row + int(i),
        )
    return table


def _check_columns(
    path: Path,
    table: np.ndarray,
    col: dict[str, int],
    first_row: int,
    movement_names: tuple[str, ...],
) -> None:
    """Whole numbers in ``race``, ``t_ms`` (and ``lap``); every movement within its range."""
    for name in ("race", "t_ms", *(["lap"] if "lap" in col else [])):
        values = table[:, col[name]]
        frac = np.flatnonzero(values != np.round(values))
        if len(frac):
            i = int(frac[0])
            raise DataFileError(
                path,
                f"column {name!r} must hold whole numbers, got {values[i]!r}",
                row=first_row + i,
            )
    for name in movement_names:
        low, high = MOVEMENT_RANGES.get(name, (-np.inf, np.inf))
        values = table[:, col[name]]
        out = np.flatnonzero((values < low - 1e-6) | (values > high + 1e-6))
        if len(out):
            i = int(out[0])
            raise DataFileError(
                path,
                f"column {name!r}: {values[i]:g} is outside its range [{low:g}, {high:g}]",
                row=first_row + i,
            )


def _race_bounds(path: Path, race_ids: np.ndarray, first_row: int) -> np.ndarray:
    """The first row of every race and the end of the last, once the races are checked to be
    numbered 0..R-1, one after the other."""
    if len(race_ids):
        jumps = np.flatnonzero(np.diff(race_ids) != 0) + 1
        previous = np.concatenate(([-1.0], race_ids[jumps - 1]))
        firsts = np.concatenate(([0], jumps))
        bad = np.flatnonzero(race_ids[firsts] != previous + 1)
        if len(bad):
            i = int(firsts[bad[0]])
            raise DataFileError(
                path,
                f"race {int(race_ids[i])} where race {int(previous[bad[0]] + 1)} was expected "
                "(races are numbered 0..R-1, one after the other)",
                row=first_row + i,
            )
    starts = np.flatnonzero(np.diff(race_ids) != 0) + 1 if len(race_ids) else np.zeros(0, int)
    return (
        np.concatenate(([0], starts, [len(race_ids)])).astype(int)
        if len(race_ids)
        else np.zeros(1, int)
    )


def _check_race(
    path: Path,
    r: int,
    rows: tuple[int, int],
    race_ids: np.ndarray,
    t_ms: np.ndarray,
    dt: int,
    expected: list[dict[str, Any]],
    first_row: int,
) -> None:
    """Race ``r`` (table rows ``lo..hi``): its number, ticks of ``dt`` from 0, and a tick count
    that matches its metadata entry."""
    lo, hi = rows
    if race_ids[lo] != r:
        raise DataFileError(
            path,
            f"race {int(race_ids[lo])} where race {r} was expected "
            "(races are numbered 0..R-1, one after the other)",
            row=first_row + lo,
        )
    times = t_ms[lo:hi]
    if times[0] != 0:
        raise DataFileError(
            path, f"race {r} starts at t_ms {times[0]:g}, expected 0", row=first_row + lo
        )
    steps = np.diff(times)
    wrong = np.flatnonzero(steps != dt)
    if len(wrong):
        i = lo + int(wrong[0]) + 1
        if steps[wrong[0]] < 0:
            problem = f"time goes backwards: t_ms {t_ms[i]:g} after {t_ms[i - 1]:g}"
        else:
            problem = (
                f"tick of {steps[wrong[0]]:g} ms (t_ms {t_ms[i - 1]:g} -> {t_ms[i]:g}), "
                f"expected dt_ms = {dt}"
            )
        raise DataFileError(path, problem, row=first_row + i)
    if r >= len(expected):
        raise DataFileError(
            path,
            f"race {r} is not listed in the metadata ({len(expected)} races)",
            row=first_row + lo,
        )
    if hi - lo != expected[r]["n_ticks"]:
        problem = "file truncated?" if hi - lo < expected[r]["n_ticks"] else "extra rows?"
        raise DataFileError(
            path,
            f"race {r} has {hi - lo} ticks, the metadata says {expected[r]['n_ticks']} ({problem})",
            row=first_row + hi - 1,
        )


def _race_log(
    table: np.ndarray,
    col: dict[str, int],
    rows: tuple[int, int],
    info: dict[str, Any],
    movement_names: tuple[str, ...],
    dt: int,
) -> RaceLog:
    """The checked table rows ``lo..hi`` with their metadata entry ``info`` as one race."""
    lo, hi = rows
    states = {name: table[lo:hi, col[name]].copy() for name in STATE_FIELDS if name in col}
    return RaceLog(
        t_ms=table[lo:hi, col["t_ms"]].astype(np.int64),
        movements=table[lo:hi, [col[n] for n in movement_names]].astype(np.float32),
        states=states,
        lap=table[lo:hi, col["lap"]].astype(np.int32) if "lap" in col else None,
        start={k: float(v) for k, v in dict(info.get("start") or {}).items()},
        lap_times_s=[float(t) for t in info.get("lap_times_s", [])],
        finished=bool(info.get("finished", False)),
        off_track=bool(info.get("off_track", False)),
        movement_names=movement_names,
        dt_ms=dt,
    )


def _build(
    path: Path,
    metadata: dict[str, Any],
    columns: list[str],
    table: np.ndarray,
    first_row: int,
    movement_names: tuple[str, ...],
) -> DemoSet:
    """The parsed table and metadata as a :class:`DemoSet`, every race checked against its
    metadata entry (the first problem raises :class:`DataFileError` naming its row)."""
    col = {name: j for j, name in enumerate(columns)}
    dt = int(metadata["dt_ms"])
    race_ids = table[:, col["race"]]
    t_ms = table[:, col["t_ms"]]
    _check_columns(path, table, col, first_row, movement_names)
    expected = metadata["races"]
    bounds = _race_bounds(path, race_ids, first_row)
    races: list[RaceLog] = []
    for r in range(len(bounds) - 1):
        rows = int(bounds[r]), int(bounds[r + 1])
        _check_race(path, r, rows, race_ids, t_ms, dt, expected, first_row)
        races.append(_race_log(table, col, rows, expected[r], movement_names, dt))
    if len(races) < len(expected):
        missing = len(expected) - len(races)
        raise DataFileError(
            path,
            f"the metadata lists {len(expected)} races but the file holds {len(races)} "
            f"({missing} missing: file truncated?)",
            row=first_row + len(table) - 1 if len(table) else 3,
        )
    metadata = {k: v for k, v in metadata.items() if k != "races"}
    return DemoSet(races, metadata)
