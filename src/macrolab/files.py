"""Writing output files so that a crash or Ctrl-C never leaves a half-written one.

Every writer goes through a temporary file in the target's folder, then ``os.replace`` (atomic
on one file system): a reader sees the old file or the new one, never a part.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process's umask (read by setting it, so set it straight back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], write: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then move it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temp, 0o666 & ~_umask())  # mkstemp makes it private; a file is made 0666 - umask
        os.replace(temp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` as UTF-8, byte for byte (no newline translation), atomically."""
    data = text.encode("utf-8")
    return atomic_write_bytes(path, lambda handle: handle.write(data))


def atomic_save_figure(path: str | os.PathLike[str], figure: Any, **savefig: Any) -> Path:
    """Save a matplotlib figure atomically (the format from ``path``'s suffix unless given)."""
    savefig.setdefault("format", Path(path).suffix.lstrip(".") or "png")
    return atomic_write_bytes(path, lambda handle: figure.savefig(handle, **savefig))
