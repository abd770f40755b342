"""Importing other people's telemetry: a CSV of time, steer, throttle and brake.

Sim-racing tools and data loggers export driver inputs at their own rate (often 60 Hz), under
their own column names and scales (steering in wheel degrees, pedals in percent, ...). A
*mapping* (config group ``telemetry``; see ``conf/telemetry/sim_racing_60hz.yaml``) says which
column is which and how to scale it into normalised units; the samples are then resampled onto
our 20 ms tick and become a :class:`~macrolab.demonstrations.demofile.DemoSet` that segments
like our own recordings.

Mapping keys::

    delimiter: ","            # field separator
    skip_rows: 0              # lines before the header (logger banners)
    skip_after_header: 0      # lines after the header (a units row)
    time: {column: Time, unit: s}          # s or ms; must increase within a race
    race_column: null         # a new race wherever this column's value changes (e.g. a session)
    lap_column: Lap           # optional: lap counter; lap times from its increments
    resample: hold            # hold (value of the last sample, like a held input) or linear
    movements:
      steer: {column: Steer, from: [450, -450]}   # linear map: 450 -> -1, -450 -> +1
      accel: {column: Throttle, from: [0, 100]}   # 0 -> 0, 100 -> 1
      brake: {column: Brake, from: [0, 100]}
    states:                   # optional per-tick states, value * scale + offset
      speed_mps: {column: Speed, scale: 0.27778}

``from: [a, b]`` maps a to the low end of the movement's range and b to the high end (so the
order flips a sign); values beyond are clipped. ``scale``/``offset`` are the alternative.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.config import to_container
from macrolab.demonstrations.demofile import DemoSet
from macrolab.demonstrations.recording import STATE_FIELDS, RaceLog
from macrolab.errors import ConfigError, DataFileError
from macrolab.files import atomic_write_text
from macrolab.units import DRIVING_MOVEMENTS, MOVEMENT_RANGES, TICK_MS

MAPPING_KEYS = (
    "name",
    "delimiter",
    "skip_rows",
    "skip_after_header",
    "time",
    "race_column",
    "lap_column",
    "resample",
    "movements",
    "states",
)


def _column_transform(where: str, spec: Any, target: tuple[float, float] | None):
    """(column name, function raw -> scaled) for one column spec."""
    if isinstance(spec, str):
        spec = {"column": spec}
    if not isinstance(spec, Mapping) or not isinstance(spec.get("column"), str):
        raise ConfigError(f"{where}: expected {{column: <name>, ...}}, got {spec!r}")
    allowed = {"column", "from", "scale", "offset"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r}; expected one of: {', '.join(sorted(allowed))}"
        )
    column = spec["column"]
    if "from" in spec:
        if "scale" in spec or "offset" in spec:
            raise ConfigError(f"{where}: give either 'from' or 'scale'/'offset', not both")
        if target is None:
            raise ConfigError(f"{where}: 'from' needs a movement range; use scale/offset")
        source = spec["from"]
        if (
            not isinstance(source, list | tuple)
            or len(source) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in source)
            or source[0] == source[1]
        ):
            raise ConfigError(f"{where}.from must be two different numbers [a, b], got {source!r}")
        a, b = float(source[0]), float(source[1])
        low, high = target

        def transform(raw: np.ndarray) -> np.ndarray:
            return low + (raw - a) * (high - low) / (b - a)

        return column, transform
    scale = spec.get("scale", 1.0)
    offset = spec.get("offset", 0.0)
    for key, value in (("scale", scale), ("offset", offset)):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}.{key} must be a number, got {value!r}")

    def transform(raw: np.ndarray) -> np.ndarray:
        return raw * float(scale) + float(offset)

    return column, transform


class TelemetryMapping:
    """A checked ``telemetry`` config: which column is which, and how to scale it."""

    def __init__(self, cfg: Mapping[str, Any]) -> None:
        node = to_container(cfg)
        unknown = sorted(set(node) - set(MAPPING_KEYS))
        if unknown:
            raise ConfigError(
                f"telemetry: unknown key {unknown[0]!r}; expected one of: "
                f"{', '.join(k for k in MAPPING_KEYS if k != 'name')}"
            )
        self.delimiter = str(node.get("delimiter", ","))
        self.skip_rows = _count(node, "skip_rows")
        self.skip_after_header = _count(node, "skip_after_header")
        time = node.get("time", {"column": "time", "unit": "s"})
        if isinstance(time, str):
            time = {"column": time}
        if not isinstance(time, Mapping) or not isinstance(time.get("column"), str):
            raise ConfigError(
                f"telemetry.time: expected {{column: <name>, unit: s|ms}}, got {time!r}"
            )
        unit = time.get("unit", "s")
        if unit not in ("s", "ms"):
            raise ConfigError(f"telemetry.time.unit must be 's' or 'ms', got {unit!r}")
        self.time_column = time["column"]
        self.time_to_ms = 1000.0 if unit == "s" else 1.0
        self.race_column = node.get("race_column")
        self.lap_column = node.get("lap_column")
        for key in ("race_column", "lap_column"):
            value = node.get(key)
            if value is not None and not isinstance(value, str):
                raise ConfigError(f"telemetry.{key} must be a column name or null, got {value!r}")
        self.resample = node.get("resample", "hold")
        if self.resample not in ("hold", "linear"):
            raise ConfigError(
                f"telemetry.resample must be 'hold' or 'linear', got {self.resample!r}"
            )
        movements = node.get("movements")
        if not isinstance(movements, Mapping) or not movements:
            raise ConfigError(
                "telemetry.movements: map each movement (steer, accel, brake) to a column"
            )
        missing = [n for n in DRIVING_MOVEMENTS if n not in movements]
        if missing:
            raise ConfigError(f"telemetry.movements: no column given for movement {missing[0]!r}")
        extra = [n for n in movements if n not in DRIVING_MOVEMENTS]
        if extra:
            raise ConfigError(
                f"telemetry.movements: unknown movement {extra[0]!r}; movements: {', '.join(DRIVING_MOVEMENTS)}"
            )
        self.movements = {
            name: _column_transform(
                f"telemetry.movements.{name}", movements[name], MOVEMENT_RANGES[name]
            )
            for name in DRIVING_MOVEMENTS
        }
        states = node.get("states") or {}
        if not isinstance(states, Mapping):
            raise ConfigError("telemetry.states: expected a mapping of state name -> column spec")
        bad = [n for n in states if n not in STATE_FIELDS]
        if bad:
            raise ConfigError(
                f"telemetry.states: unknown state {bad[0]!r}; states: {', '.join(STATE_FIELDS)}"
            )
        self.states = {
            name: _column_transform(f"telemetry.states.{name}", spec, None)
            for name, spec in states.items()
        }

    def columns(self) -> list[str]:
        """Every column this mapping reads."""
        names = [self.time_column]
        names += [c for c, _ in self.movements.values()]
        names += [c for c, _ in self.states.values()]
        names += [c for c in (self.race_column, self.lap_column) if c]
        return list(dict.fromkeys(names))


def _count(node: Mapping[str, Any], key: str) -> int:
    value = node.get(key, 0)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"telemetry.{key} must be a whole number >= 0, got {value!r}")
    return value


def _read_lines(path: Path) -> list[str]:
    """The telemetry file's lines (UTF-8, a byte-order mark dropped)."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataFileError(path, "no such telemetry file") from None
    except OSError as error:
        raise DataFileError(path, f"cannot read: {error.strerror or error}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataFileError(path, f"not a text CSV (byte {error.start} is not UTF-8)") from None
    return text.splitlines()


def _header_index(
    path: Path, lines: list[str], spec: TelemetryMapping
) -> tuple[int, dict[str, int]]:
    """The header's number of fields and the field index of every column ``spec`` reads."""
    header_row = spec.skip_rows + 1
    if len(lines) < header_row:
        raise DataFileError(path, "file is empty (no header line)")
    header = [c.strip().strip('"') for c in lines[spec.skip_rows].split(spec.delimiter)]
    index = {}
    for name in spec.columns():
        if name not in header:
            shown = ", ".join(header[:12]) + (", ..." if len(header) > 12 else "")
            raise DataFileError(
                path, f"missing column {name!r} (header has: {shown})", row=header_row
            )
        index[name] = header.index(name)
    return len(header), index


def _parse_body(
    path: Path, lines: list[str], spec: TelemetryMapping, fields_per_row: int, index: dict[str, int]
) -> tuple[np.ndarray, np.ndarray]:
    """The data rows as numbers, one column per :meth:`TelemetryMapping.columns`, and each
    row's line number in the file."""
    first = spec.skip_rows + 1 + spec.skip_after_header
    body = [(first + i + 1, line) for i, line in enumerate(lines[first:]) if line.strip()]
    if not body:
        raise DataFileError(path, "no data rows after the header")
    wanted = spec.columns()
    values = np.empty((len(body), len(wanted)), np.float64)
    for r, (row, line) in enumerate(body):
        fields = line.split(spec.delimiter)
        if len(fields) < fields_per_row:
            raise DataFileError(
                path, f"expected {fields_per_row} fields, got {len(fields)} (truncated?)", row=row
            )
        for c, name in enumerate(wanted):
            text_value = fields[index[name]].strip().strip('"')
            try:
                value = float(text_value)
            except ValueError:
                raise DataFileError(
                    path, f"column {name!r}: {text_value!r} is not a number", row=row
                ) from None
            if not np.isfinite(value):
                raise DataFileError(
                    path, f"column {name!r}: {text_value!r} is not a finite number", row=row
                )
            values[r, c] = value
    return values, np.array([row for row, _ in body])


def _split_races(
    path: Path,
    spec: TelemetryMapping,
    values: np.ndarray,
    rows: np.ndarray,
    time_ms: np.ndarray,
    dt_ms: int,
) -> list[RaceLog]:
    """The recording cut into races (where ``race_column`` changes), each resampled to
    ``dt_ms`` ticks; races shorter than one tick are dropped."""
    col = {name: j for j, name in enumerate(spec.columns())}
    if spec.race_column:
        race_key = values[:, col[spec.race_column]]
        cuts = np.flatnonzero(np.diff(race_key) != 0) + 1
    else:
        cuts = np.zeros(0, int)
    bounds = np.concatenate(([0], cuts, [len(values)])).astype(int)
    races = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        t = time_ms[lo:hi]
        steps = np.diff(t)
        bad = np.flatnonzero(steps <= 0)
        if len(bad):
            i = lo + int(bad[0]) + 1
            what = "goes backwards" if steps[bad[0]] < 0 else "does not advance"
            raise DataFileError(
                path,
                f"time {what}: {spec.time_column} {values[i, col[spec.time_column]]:g} after "
                f"{values[i - 1, col[spec.time_column]]:g}",
                row=int(rows[i]),
            )
        races.append(_resample_race(spec, values[lo:hi], col, t - t[0], dt_ms))
    return [race for race in races if len(race)]


def import_telemetry(
    path: str | Path,
    mapping: Mapping[str, Any] | TelemetryMapping,
    *,
    dt_ms: int = TICK_MS,
    metadata: Mapping[str, Any] | None = None,
) -> DemoSet:
    """Read a telemetry CSV, map and scale its columns, resample to ``dt_ms`` ticks.

    Every problem with the file (missing column, text where a number belongs, NaN, time not
    increasing) raises :class:`DataFileError` naming the file and the line.
    """
    path = Path(path)
    spec = mapping if isinstance(mapping, TelemetryMapping) else TelemetryMapping(mapping)
    lines = _read_lines(path)
    fields_per_row, index = _header_index(path, lines, spec)
    values, rows = _parse_body(path, lines, spec, fields_per_row, index)
    time_ms = values[:, spec.columns().index(spec.time_column)] * spec.time_to_ms
    races = _split_races(path, spec, values, rows, time_ms, dt_ms)
    if not races:
        raise DataFileError(path, f"the recording is shorter than one tick ({dt_ms} ms)")
    meta = {
        "simulator": None,
        "track": None,
        "track_length_m": None,
        "dt_ms": dt_ms,
        "demonstrator": {"name": "telemetry", "path": str(path)},
        "seed": None,
        "source_rate_hz": float(1000.0 / np.median(np.diff(time_ms))) if len(time_ms) > 1 else None,
    }
    meta.update(dict(metadata or {}))
    return DemoSet(races, meta)


def _resample_race(
    spec: TelemetryMapping, values: np.ndarray, col: dict[str, int], t_ms: np.ndarray, dt_ms: int
) -> RaceLog:
    n_ticks = int(t_ms[-1] // dt_ms)
    # tick k holds from k*dt to (k+1)*dt; its input is the one in effect at the tick's start
    tick_times = np.arange(n_ticks, dtype=np.float64) * dt_ms

    def sample(raw: np.ndarray, times: np.ndarray) -> np.ndarray:
        if spec.resample == "linear":
            return np.interp(times, t_ms, raw)
        index = np.searchsorted(t_ms, times, side="right") - 1
        return raw[np.clip(index, 0, len(raw) - 1)]

    movements = np.empty((n_ticks, len(DRIVING_MOVEMENTS)), np.float64)
    for j, name in enumerate(DRIVING_MOVEMENTS):
        column, transform = spec.movements[name]
        low, high = MOVEMENT_RANGES[name]
        movements[:, j] = np.clip(transform(sample(values[:, col[column]], tick_times)), low, high)
    end_times = tick_times + dt_ms
    states = {
        name: transform(sample(values[:, col[column]], end_times))
        for name, (column, transform) in spec.states.items()
    }
    lap = None
    lap_times: list[float] = []
    if spec.lap_column:
        laps_raw = values[:, col[spec.lap_column]]
        lap_now = sample(laps_raw, end_times)
        lap = (lap_now - laps_raw[0]).astype(np.int32)
        changes = np.flatnonzero(np.diff(laps_raw) > 0) + 1
        crossings = np.concatenate(([0.0], t_ms[changes])) / 1000.0
        lap_times = [float(t) for t in np.diff(crossings)]
    return RaceLog(
        t_ms=np.arange(n_ticks, dtype=np.int64) * dt_ms,
        movements=movements.astype(np.float32),
        states=states,
        lap=lap,
        start={},
        lap_times_s=lap_times,
        finished=True,
        off_track=False,
        movement_names=DRIVING_MOVEMENTS,
        dt_ms=dt_ms,
    )


def export_telemetry(
    demo: DemoSet,
    path: str | Path,
    mapping: Mapping[str, Any] | TelemetryMapping,
    *,
    rate_hz: float = 60.0,
) -> Path:
    """Write a demonstration as a telemetry CSV in ``mapping``'s columns and scales.

    The inverse of :func:`import_telemetry` (samples at ``rate_hz`` of the held tick inputs;
    one ``race_column`` value per race if the mapping has one), for exchanging recordings with
    other tools and for testing importers. Written atomically.
    """
    import io

    spec = mapping if isinstance(mapping, TelemetryMapping) else TelemetryMapping(mapping)
    raw_spec = to_container(mapping) if not isinstance(mapping, TelemetryMapping) else None
    if len(demo.races) > 1 and not spec.race_column:
        raise ConfigError(
            "telemetry export: the mapping has no race_column, so write one race per file "
            f"(this demonstration has {len(demo.races)} races)"
        )
    header = spec.columns()
    out = io.StringIO()
    out.write(spec.delimiter.join(header) + "\n")
    for race_id, race in enumerate(demo.races):
        # samples up to and including the end of the last tick (where the last lap completes)
        n = int(np.floor(len(race) * race.dt_ms / 1000.0 * rate_hz + 1e-9)) + 1
        times_ms = np.arange(n) * 1000.0 / rate_hz
        tick = np.minimum((times_ms // race.dt_ms).astype(int), len(race) - 1)
        columns: dict[str, np.ndarray] = {spec.time_column: times_ms / spec.time_to_ms}
        for j, name in enumerate(DRIVING_MOVEMENTS):
            column, _ = spec.movements[name]
            columns[column] = _inverse(
                raw_spec, "movements", name, race.movements[tick, j].astype(np.float64)
            )
        for name, (column, _) in spec.states.items():
            if name in race.states:
                columns[column] = _inverse(raw_spec, "states", name, race.states[name][tick])
            else:
                columns[column] = np.zeros(n)
        if spec.lap_column:
            columns[spec.lap_column] = race.lap[tick] if race.lap is not None else np.zeros(n)
        if spec.race_column:
            columns[spec.race_column] = np.full(n, race_id)
        table = np.column_stack([columns[c] for c in header])
        np.savetxt(out, table, fmt="%.6f", delimiter=spec.delimiter)
    return atomic_write_text(path, out.getvalue())


def _inverse(
    raw: Mapping[str, Any] | None, group: str, name: str, values: np.ndarray
) -> np.ndarray:
    spec = (raw or {}).get(group, {}).get(name, {}) if raw is not None else {}
    if isinstance(spec, str):
        spec = {"column": spec}
    if "from" in spec:
        a, b = (float(v) for v in spec["from"])
        low, high = MOVEMENT_RANGES[name]
        return a + (values - low) * (b - a) / (high - low)
    scale = float(spec.get("scale", 1.0))
    offset = float(spec.get("offset", 0.0))
    return (values - offset) / scale
