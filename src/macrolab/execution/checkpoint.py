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

import hashlib
import json
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.errors import DataFileError
from macrolab.files import atomic_write_bytes

FORMAT_NAME = "macrolab-training-checkpoint"
SCHEMA_VERSION = 1


def fingerprint_part(value: Any) -> str:
    """A short stable hash of a plain value (configs) or of arrays (macros)."""
    digest = hashlib.sha256()
    _feed(digest, value)
    return digest.hexdigest()[:16]


def _feed(digest: Any, value: Any) -> None:
    if isinstance(value, np.ndarray):
        digest.update(str(value.dtype).encode() + str(value.shape).encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, list | tuple):
        digest.update(b"[")
        for item in value:
            _feed(digest, item)
        digest.update(b"]")
    elif isinstance(value, Mapping):
        digest.update(b"{")
        for key in sorted(value, key=str):
            digest.update(str(key).encode() + b":")
            _feed(digest, value[key])
        digest.update(b"}")
    else:
        digest.update(json.dumps(value, sort_keys=True, default=str).encode())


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
        "rng_state": _jsonable(rng_state),
        **{key: _jsonable(value) for key, value in header.items()},
    }
    payload = {f"array__{k}": np.asarray(v) for k, v in arrays.items()}
    payload["header"] = np.frombuffer(json.dumps(document).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda handle: np.savez(handle, **payload))
    return path


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint; a missing, foreign or damaged file is a one-line DataFileError."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "no such checkpoint file")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data["header"]).decode())
            arrays = {
                key.removeprefix("array__"): data[key]
                for key in data.files
                if key.startswith("array__")
            }
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError):
        raise DataFileError(path, "is not a macrolab training checkpoint (.npz)") from None
    if header.get("format") != FORMAT_NAME:
        raise DataFileError(path, f"format is {header.get('format')!r}, expected {FORMAT_NAME!r}")
    if header.get("schema_version") != SCHEMA_VERSION:
        raise DataFileError(
            path,
            f"schema_version is {header.get('schema_version')!r}; this macrolab reads "
            f"{SCHEMA_VERSION}",
        )
    episode = int(header.pop("episode"))
    fingerprint = header.pop("fingerprint")
    rng_state = header.pop("rng_state")
    return Checkpoint(episode, fingerprint, rng_state, arrays, header)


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


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
