"""Training checkpoints: everything needed to continue a run exactly, written atomically.

A checkpoint is one ``.npz`` file: the learner's arrays (Q-table, visit counts), the curves so
far, the fitted discretiser edges, and a JSON header with the episode reached, the training
random generator's exact state and a fingerprint of the configuration (one hash per part:
simulator, discretiser, reward, learner, training, macros, seed). Resuming checks the
fingerprint first, so a checkpoint from another config is refused with one line naming the
parts that differ, before any work.

Files are written to a temporary file in the same folder and moved into place with
``os.replace``, so an interrupted write never leaves a half-written checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.bounded import TooLarge, loads_json
from macrolab.errors import DataFileError
from macrolab.files import atomic_write_bytes, jsonable

FORMAT_NAME = "macrolab-training-checkpoint"
SCHEMA_VERSION = 1


@dataclass
class Checkpoint:
    """A loaded checkpoint.

    Attributes:
        episode: episodes completed (training continues at this 0-based episode).
        fingerprint: config part -> hash.
        rng_state: the training generator's ``bit_generator.state``.
        arrays: learner arrays and curves by name.
        header: the rest of the JSON header (discretiser spec, evaluations so far...).
    """

    episode: int
    fingerprint: dict[str, str]
    rng_state: dict[str, Any]
    arrays: dict[str, np.ndarray]
    header: dict[str, Any]


def save_checkpoint(
    path: str | os.PathLike[str],
    *,
    episode: int,
    fingerprint: Mapping[str, str],
    rng_state: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    header: Mapping[str, Any],
) -> Path:
    """Write a checkpoint atomically (temp file in the same folder, then ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {
        "format": FORMAT_NAME,
        "schema_version": SCHEMA_VERSION,
        "episode": int(episode),
        "fingerprint": dict(fingerprint),
        "rng_state": jsonable(rng_state),
        **{key: jsonable(value) for key, value in header.items()},
    }
    payload = {f"array__{k}": np.asarray(v) for k, v in arrays.items()}
    payload["header"] = np.frombuffer(json.dumps(document).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda handle: np.savez(handle, **payload))
    return path


MAX_CHECKPOINT_BYTES = 8 * 1024**3  # the arrays' expanded size; far above any real run's


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint; a missing, foreign or damaged file is a one-line DataFileError.

    This checks the file's own structure (header fields and their types, numeric arrays, a
    bounded size); :func:`check_against` then checks every array against the config.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "no such checkpoint file")
    if path.stat().st_size == 0:
        raise DataFileError(path, "is empty (0 bytes); expected a macrolab training checkpoint")
    not_one = "is not a macrolab training checkpoint (.npz)"
    try:
        with zipfile.ZipFile(path) as archive:
            expanded = sum(info.file_size for info in archive.infolist())
        if expanded > MAX_CHECKPOINT_BYTES:
            raise DataFileError(path, f"{not_one}: its arrays expand to {expanded:,} bytes")
        with np.load(path, allow_pickle=False) as data:
            raw = data["header"]
            arrays = {
                key.removeprefix("array__"): data[key]
                for key in data.files
                if key.startswith("array__")
            }
        if raw.dtype != np.uint8 or raw.ndim != 1:
            raise DataFileError(path, f"{not_one}: its header is not JSON bytes")
        header = loads_json(bytes(raw).decode())
    except DataFileError:
        raise
    except TooLarge as error:
        raise DataFileError(path, f"{not_one}: its header {error}") from None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, NotImplementedError):
        raise DataFileError(path, not_one) from None
    if not isinstance(header, dict):
        raise DataFileError(path, f"{not_one}: its header is not a JSON object")
    if header.get("format") != FORMAT_NAME:
        raise DataFileError(path, f"format is {header.get('format')!r}, expected {FORMAT_NAME!r}")
    if header.get("schema_version") != SCHEMA_VERSION:
        raise DataFileError(
            path,
            f"schema_version is {header.get('schema_version')!r}; this macrolab reads "
            f"{SCHEMA_VERSION}",
        )
    episode = header.pop("episode", None)
    if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
        raise DataFileError(path, f"episode is {episode!r}, expected a whole number >= 0")
    fingerprint = header.pop("fingerprint", None)
    if not isinstance(fingerprint, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in fingerprint.items()
    ):
        raise DataFileError(path, "fingerprint must map config parts to their hashes")
    rng_state = header.pop("rng_state", None)
    if not isinstance(rng_state, dict) or not isinstance(rng_state.get("bit_generator"), str):
        raise DataFileError(path, "rng_state must be a random generator's state (a mapping)")
    for name, array in arrays.items():
        if array.dtype.kind not in "biuf":
            raise DataFileError(path, f"array {name!r} holds {array.dtype}, expected numbers")
    return Checkpoint(episode, fingerprint, rng_state, arrays, header)


def check_against(
    path: str | os.PathLike[str],
    checkpoint: Checkpoint,
    expected: Mapping[str, np.ndarray],
    *,
    episodes: int,
    n_macros: int,
) -> None:
    """Refuse a checkpoint whose arrays or evaluations do not fit the config it claims.

    ``expected`` holds, for each array the run needs, a fresh one as the config makes it (the
    learner's ``state_dict()`` and empty curves for ``checkpoint.episode`` episodes): each
    saved array must be there with the same shape and kind of number, finite where the fresh
    one is, and counts (``visits``, ``macro_usage``, ``ticks``, ``decisions``) >= 0. Nothing
    is broadcast or filled in: a wrong shape is refused, naming the array.
    """
    if checkpoint.episode > episodes:
        return  # the caller says that training.episodes is fewer than the episodes done
    for name, fresh in expected.items():
        saved = checkpoint.arrays.get(name)
        if saved is None:
            raise DataFileError(path, f"array {name!r} is missing")
        if saved.shape != fresh.shape:
            raise DataFileError(
                path,
                f"array {name!r} has shape {saved.shape}, expected {fresh.shape} for this "
                f"config at episode {checkpoint.episode}",
            )
        kinds = {"b": "b", "i": "iu", "u": "iu", "f": "f"}.get(fresh.dtype.kind, fresh.dtype.kind)
        if saved.dtype.kind not in kinds:
            raise DataFileError(path, f"array {name!r} holds {saved.dtype}, expected {fresh.dtype}")
        if saved.dtype.kind == "f" and np.isfinite(fresh).all() and not np.isfinite(saved).all():
            raise DataFileError(path, f"array {name!r} has values that are not finite (NaN?)")
        leaf = name.rsplit("__", 1)[-1]
        if leaf in ("visits", "macro_usage", "ticks", "decisions") and (saved < 0).any():
            raise DataFileError(path, f"array {name!r} has negative counts")
    for key in ("wall_s", "cpu_s"):
        spent = checkpoint.header.get(key, 0.0)
        if (
            isinstance(spent, bool)
            or not isinstance(spent, int | float)
            or not 0 <= spent < math.inf
        ):
            raise DataFileError(
                path, f"{key} is {spent!r}, expected the seconds trained so far (>= 0)"
            )
    evaluations = checkpoint.header.get("evaluations", [])
    if not isinstance(evaluations, list):
        raise DataFileError(path, "evaluations must be a list")
    for i, item in enumerate(evaluations):
        problem = _evaluation_problem(item, episodes=checkpoint.episode, n_macros=n_macros)
        if problem:
            raise DataFileError(path, f"evaluations[{i}]: {problem}")


def _evaluation_problem(item: Any, *, episodes: int, n_macros: int) -> str | None:
    def whole(value: Any, low: int, high: float) -> bool:
        return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high

    def number(value: Any) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool) and abs(value) < 1e300

    if not isinstance(item, dict):
        return "expected a mapping"
    keys = ("episode", "section_time_s", "completed", "off_track", "return", "ticks")
    missing = [key for key in (*keys, "decisions", "macros") if key not in item]
    if missing:
        return f"missing {', '.join(missing)}"
    if not whole(item["episode"], 0, episodes):
        return f"episode is {item['episode']!r}, expected 0..{episodes}"
    if item["section_time_s"] is not None and not number(item["section_time_s"]):
        return f"section_time_s is {item['section_time_s']!r}, expected a number or null"
    if not (isinstance(item["completed"], bool) and isinstance(item["off_track"], bool)):
        return "completed and off_track must be true or false"
    if not number(item["return"]):
        return f"return is {item['return']!r}, expected a number"
    if not (whole(item["ticks"], 0, 2**62) and whole(item["decisions"], 0, 2**62)):
        return "ticks and decisions must be whole numbers >= 0"
    macros = item["macros"]
    if not isinstance(macros, list) or not all(whole(m, 0, n_macros - 1) for m in macros):
        return f"macros must be a list of macro indices 0..{n_macros - 1}"
    return None


def restore_rng(path: str | os.PathLike[str], rng: np.random.Generator, state: Any) -> None:
    """Set ``rng`` to a saved state, refusing one that its bit generator cannot take."""
    try:
        if state.get("bit_generator") != type(rng.bit_generator).__name__:
            raise ValueError
        rng.bit_generator.state = state
    except (ValueError, TypeError, KeyError, OverflowError, AttributeError):
        raise DataFileError(
            path,
            f"rng_state is not a valid {type(rng.bit_generator).__name__} state; the checkpoint "
            "is damaged",
        ) from None


def check_fingerprint(
    path: str | os.PathLike[str], checkpoint: Checkpoint, expected: Mapping[str, str]
) -> None:
    """Refuse a checkpoint written by another config, naming the parts that differ."""
    differ = sorted(
        key
        for key in set(expected) | set(checkpoint.fingerprint)
        if expected.get(key) != checkpoint.fingerprint.get(key)
    )
    if differ:
        raise DataFileError(
            path,
            "checkpoint was written by another configuration (differs in: "
            f"{', '.join(differ)}); resume it with the config it was trained with",
        )
