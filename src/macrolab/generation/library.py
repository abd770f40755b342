"""Macro libraries: the selected (or hand-defined) macro-actions and their versioned file.

A :class:`MacroLibrary` is what the generation stage hands to the execution stage: K macros,
each a short sequence of primitive actions (movements held for a duration) with its provenance.

File format (``format: macrolab-macro-library``, ``schema_version: 1``), JSON as written by
:meth:`MacroLibrary.save`; :meth:`MacroLibrary.load` also reads the same structure as YAML,
for libraries written by hand::

    format: macrolab-macro-library
    schema_version: 1
    units: normalised            # optional; "device" = the paper's scale (steer 40..60, pedals 50..100)
    movement_names: [steer, accel, brake]
    metadata: {description: "..."}   # optional, free-form
    macros:
      - name: hard-left          # optional
        primitives:              # one mapping per primitive, or a list [steer, accel, brake, duration_ms]
          - {steer: 1.0, accel: 0.6, brake: 0.0, duration_ms: 1500}
          - [0.0, 0.6, 0.0, 500]
        provenance: {race: 0, start: 12, stop: 15, selector: maximin, distance: diff}  # optional

Provenance of a generated macro: ``race`` (race id), ``start`` / ``stop`` (its primitive rows
``[start, stop)`` in the source CSV's data rows, 0-based), ``candidate`` (index in generation
order), ``selector``, ``distance``, ``source`` (the primitive CSV). Movements are stored in
normalised units (0 = no input); durations in whole ms.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from macrolab.bounded import TooLarge, loads_json, loads_yaml, read_bytes
from macrolab.errors import DataFileError
from macrolab.files import atomic_write_text, jsonable
from macrolab.generation.candidates import Candidates
from macrolab.primitives import Primitives
from macrolab.units import (
    DEVICE_RANGES,
    DRIVING_MOVEMENTS,
    MOVEMENT_RANGES,
    device_to_normalised,
    ms_to_ticks,
)

FORMAT_NAME = "macrolab-macro-library"
SCHEMA_VERSION = 1
UNITS = ("normalised", "device")
MAX_NUMBER = 1e15  # any movement or duration past this is a damaged file, not a macro


@dataclass
class Macro:
    """One macro-action: primitives held one after another.

    Attributes:
        movements: float32[n, M], normalised units.
        duration_ms: int32[n], each > 0.
        provenance: where it came from (race, start, stop, selector, distance, source...).
        name: an optional label (hand-written libraries name their macros).
    """

    movements: np.ndarray
    duration_ms: np.ndarray
    provenance: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    def __post_init__(self) -> None:
        self.movements = np.ascontiguousarray(self.movements, dtype=np.float32)
        self.duration_ms = np.ascontiguousarray(self.duration_ms, dtype=np.int32)
        if self.movements.ndim != 2 or self.movements.shape[0] != len(self.duration_ms):
            raise ValueError(
                f"movements {self.movements.shape} and duration_ms {self.duration_ms.shape} disagree"
            )

    def __len__(self) -> int:
        return len(self.duration_ms)

    @property
    def total_ms(self) -> int:
        """The macro's total duration in ms."""
        return int(self.duration_ms.sum())


class PackedMacros(NamedTuple):
    """All macros of a library in flat arrays, for compiled code.

    Macro ``k`` is rows ``offsets[k]:offsets[k + 1]``.
    """

    movements: np.ndarray  # float32[P, M]
    ticks: np.ndarray  # int32[P], macrolab.units.ms_to_ticks(duration_ms)
    offsets: np.ndarray  # int64[K + 1]


@dataclass
class MacroLibrary:
    """K macro-actions over named movements, with free-form metadata."""

    movement_names: tuple[str, ...]
    macros: list[Macro]
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.movement_names = tuple(self.movement_names)
        for k, macro in enumerate(self.macros):
            if macro.movements.shape[1] != len(self.movement_names):
                raise ValueError(
                    f"macro {k} has {macro.movements.shape[1]} movements, "
                    f"library has {len(self.movement_names)}"
                )

    def __len__(self) -> int:
        return len(self.macros)

    def packed(self) -> PackedMacros:
        """Flat ``movements float32[P, M]``, ``ticks int32[P]``, ``offsets int64[K + 1]``."""
        m = len(self.movement_names)
        lengths = np.array([len(macro) for macro in self.macros], dtype=np.int64)
        offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        if not self.macros:
            return PackedMacros(np.zeros((0, m), np.float32), np.zeros(0, np.int32), offsets)
        movements = np.concatenate([macro.movements for macro in self.macros]).astype(np.float32)
        duration = np.concatenate([macro.duration_ms for macro in self.macros])
        ticks = np.asarray(ms_to_ticks(duration), dtype=np.int32).reshape(-1)
        return PackedMacros(np.ascontiguousarray(movements), ticks, offsets)

    def as_primitives(self) -> tuple[Primitives, Candidates]:
        """The macros as one :class:`Primitives` (one race per macro) plus a span for each.

        Lets any distance compare library macros with each other or with candidates.
        """
        lengths = np.array([len(macro) for macro in self.macros], dtype=np.int64)
        offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        primitives = Primitives.from_arrays(
            np.concatenate([macro.movements for macro in self.macros]),
            np.concatenate([macro.duration_ms for macro in self.macros]),
            np.repeat(np.arange(len(self.macros), dtype=np.int32), lengths),
            self.movement_names,
        )
        return primitives, Candidates(offsets[:-1].copy(), offsets[1:].copy())

    @classmethod
    def from_candidates(
        cls,
        primitives: Primitives,
        candidates: Candidates,
        indices: Sequence[int] | np.ndarray,
        *,
        selector: str,
        distance: str,
        source: str | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> MacroLibrary:
        """The library of the candidates at ``indices`` (in that order), with provenance."""
        macros = []
        for index in np.asarray(indices, dtype=np.int64).tolist():
            start, stop = int(candidates.start[index]), int(candidates.stop[index])
            provenance: dict[str, Any] = {
                "race": int(primitives.race[start]),
                "start": start,
                "stop": stop,
                "candidate": int(index),
                "selector": selector,
                "distance": distance,
            }
            if source is not None:
                provenance["source"] = source
            macros.append(
                Macro(
                    primitives.movements[start:stop].copy(),
                    primitives.duration_ms[start:stop].copy(),
                    provenance,
                )
            )
        return cls(primitives.movement_names, macros, dict(metadata or {}))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the library as JSON (schema version :data:`SCHEMA_VERSION`), atomically."""
        names = list(self.movement_names)
        lines = [
            "{",
            f'  "format": {json.dumps(FORMAT_NAME)},',
            f'  "schema_version": {SCHEMA_VERSION},',
            '  "units": "normalised",',
            f'  "movement_names": {json.dumps(names)},',
            f'  "metadata": {json.dumps(jsonable(self.metadata), sort_keys=True)},',
            '  "macros": [',
        ]
        for k, macro in enumerate(self.macros):
            rows = []
            text = macro.movements.astype(np.float32).astype(str)
            for i in range(len(macro)):
                fields = [f'"{name}": {_json_float(text[i, j])}' for j, name in enumerate(names)]
                fields.append(f'"duration_ms": {int(macro.duration_ms[i])}')
                rows.append("      {" + ", ".join(fields) + "}")
            entry = ["    {"]
            if macro.name:
                entry.append(f'     "name": {json.dumps(macro.name)},')
            entry.append('     "primitives": [\n' + ",\n".join(rows) + "\n     ],")
            entry.append(
                f'     "provenance": {json.dumps(jsonable(macro.provenance), sort_keys=True)}'
            )
            lines.append("\n".join(entry) + ("\n    }," if k < len(self.macros) - 1 else "\n    }"))
        lines += ["  ]", "}", ""]
        atomic_write_text(Path(path), "\n".join(lines))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MacroLibrary:
        """Read a library file (JSON, or YAML for hand-written ones) and validate it.

        Raises:
            DataFileError: missing file, unreadable text, another format or schema version,
                or a malformed macro (the message names the field, e.g. ``macros[3].primitives[1]``).
        """
        path = Path(path)
        document = _parse(path)
        return _from_document(path, document)


def _parse(path: Path) -> Any:
    """The file's document, read within :mod:`macrolab.bounded`'s limits."""

    try:
        text = read_bytes(path).decode("utf-8-sig")
    except FileNotFoundError:
        raise DataFileError(path, "no such file") from None
    except IsADirectoryError:
        raise DataFileError(path, "is a folder, expected a macro library file") from None
    except UnicodeDecodeError:
        raise DataFileError(
            path, "is not UTF-8 text; expected a macro library (JSON or YAML)"
        ) from None
    except TooLarge as error:
        raise DataFileError(path, f"{error}; expected a macro library") from None
    except OSError as error:
        raise DataFileError(path, f"cannot be read: {error.strerror}") from None
    if not text.strip():
        raise DataFileError(path, "is empty; expected a macro library (JSON or YAML)")
    if path.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        try:
            return loads_json(text)
        except TooLarge as error:
            raise DataFileError(path, f"{error}; expected a macro library") from None
        except json.JSONDecodeError as error:
            raise DataFileError(path, f"is not valid JSON: {error.msg}", row=error.lineno) from None
    import yaml

    try:
        return loads_yaml(text)
    except TooLarge as error:
        raise DataFileError(path, f"{error}; expected a macro library") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        row = mark.line + 1 if mark is not None else None
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise DataFileError(path, f"is not valid YAML: {problem}", row=row) from None


def _from_document(path: Path, doc: Any) -> MacroLibrary:
    def fail(problem: str) -> DataFileError:
        return DataFileError(path, problem)

    if not isinstance(doc, dict):
        raise fail(f"expected a mapping with 'format: {FORMAT_NAME}' at the top")
    allowed = {"format", "schema_version", "units", "movement_names", "metadata", "macros"}
    for key in doc:
        if key not in allowed:
            raise fail(f"unknown top-level key {key!r}; expected: {', '.join(sorted(allowed))}")
    if doc.get("format") != FORMAT_NAME:
        raise fail(f"format is {doc.get('format')!r}, expected {FORMAT_NAME!r}")
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise fail(
            f"schema_version is {version!r}; this macrolab reads schema_version {SCHEMA_VERSION}"
        )
    units = doc.get("units", "normalised")
    if units not in UNITS:
        raise fail(f"units is {units!r}, expected one of: {', '.join(UNITS)}")
    names = doc.get("movement_names", list(DRIVING_MOVEMENTS))
    if (
        not isinstance(names, list)
        or not names
        or not all(isinstance(n, str) and n for n in names)
        or len(set(names)) != len(names)
    ):
        raise fail(f"movement_names must be a list of distinct names, got {names!r}")
    if units == "device" and tuple(names) != DRIVING_MOVEMENTS:
        raise fail(f"units: device needs movement_names {list(DRIVING_MOVEMENTS)}, got {names}")
    metadata = doc.get("metadata") or {}
    if not isinstance(metadata, dict):
        raise fail("metadata must be a mapping")
    macros_doc = doc.get("macros")
    if not isinstance(macros_doc, list) or not macros_doc:
        raise fail("macros must be a non-empty list")
    macros = [
        _macro(path, f"macros[{k}]", entry, names, units) for k, entry in enumerate(macros_doc)
    ]
    return MacroLibrary(tuple(names), macros, metadata)


def _macro(path: Path, where: str, entry: Any, names: list[str], units: str) -> Macro:
    if not isinstance(entry, dict):
        raise DataFileError(path, f"{where} must be a mapping with 'primitives'")
    for key in entry:
        if key not in ("name", "primitives", "provenance"):
            raise DataFileError(
                path, f"{where}: unknown key {key!r}; expected name, primitives, provenance"
            )
    name = entry.get("name", "")
    if not isinstance(name, str):
        raise DataFileError(path, f"{where}.name must be text, got {name!r}")
    provenance = entry.get("provenance") or {}
    if not isinstance(provenance, dict):
        raise DataFileError(path, f"{where}.provenance must be a mapping")
    rows = entry.get("primitives")
    if not isinstance(rows, list) or not rows:
        raise DataFileError(path, f"{where}.primitives must be a non-empty list")
    movements = np.empty((len(rows), len(names)), np.float64)
    duration = np.empty(len(rows), np.int64)
    for i, row in enumerate(rows):
        at = f"{where}.primitives[{i}]"
        if isinstance(row, dict):
            expected = [*names, "duration_ms"]
            for key in row:
                if key not in expected:
                    raise DataFileError(
                        path, f"{at}: unknown key {key!r}; expected {', '.join(expected)}"
                    )
            missing = [key for key in expected if key not in row]
            if missing:
                raise DataFileError(path, f"{at}: missing {', '.join(missing)}")
            values = [row[key] for key in expected]
        elif isinstance(row, list):
            if len(row) != len(names) + 1:
                raise DataFileError(
                    path,
                    f"{at} has {len(row)} values, expected {len(names) + 1} "
                    f"({', '.join(names)}, duration_ms)",
                )
            values = row
        else:
            raise DataFileError(path, f"{at} must be a mapping or a list, got {row!r}")
        for j, value in enumerate(values):
            label = names[j] if j < len(names) else "duration_ms"
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or (isinstance(value, int) and abs(value) > MAX_NUMBER)
                or not math.isfinite(value)
                or abs(value) > MAX_NUMBER
            ):
                shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:40] + "..."
                raise DataFileError(path, f"{at}.{label} is {shown}, expected a finite number")
        movements[i] = values[:-1]
        d = values[-1]
        if d != int(d) or d <= 0:
            raise DataFileError(path, f"{at}.duration_ms is {d!r}, expected whole ms > 0")
        if d > np.iinfo(np.int32).max:
            raise DataFileError(path, f"{at}.duration_ms {int(d)} is too large")
        duration[i] = int(d)
        if units == "device":
            for j, label in enumerate(names):
                low, high = DEVICE_RANGES[label]
                if not low <= movements[i, j] <= high:
                    raise DataFileError(
                        path,
                        f"{at}.{label} {values[j]} is outside the device scale's range "
                        f"[{low:g}, {high:g}] (units: device)",
                    )
            movements[i] = device_to_normalised(*movements[i])
        for j, label in enumerate(names):
            if label in MOVEMENT_RANGES:
                low, high = MOVEMENT_RANGES[label]
                if not low <= movements[i, j] <= high:
                    raise DataFileError(
                        path, f"{at}.{label} {values[j]} is outside its range [{low}, {high}]"
                    )
    return Macro(movements.astype(np.float32), duration.astype(np.int32), provenance, name)


def _json_float(text: str) -> str:
    value = float(text)
    return repr(int(value)) + ".0" if value.is_integer() else text
