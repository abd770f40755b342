"""Writing output files so that a crash or Ctrl-C never leaves a half-written one.

Every writer goes through a temporary file in the target's folder, then ``os.replace`` (atomic
on one file system): a reader sees the old file or the new one, never a part. The temporary
file's name carries the writer's process id and machine (``.<name>.<pid>-<host>.<random>.tmp``),
so the next write into the same folder removes what a killed writer left
(:func:`sweep_stale_temp_files`). A full disk (``ENOSPC``, or ``EFBIG`` past ``ulimit -f``) is raised naming the file, so the apps say
it in one line.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process's umask (read by setting it, so set it straight back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: errors of a full disk or a file size limit; ``write()`` raises them without a file name
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})
_TEMP_NAME = re.compile(
    r"^\.(?P<name>.+?)\.(?:(?P<pid>\d+)(?:-(?P<host>[0-9a-f]{8}))?\.)?[A-Za-z0-9_]{6,}"
    r"\.tmp(?:-journal|-wal|-shm)?$"
)
#: this machine, in temporary file names: on a folder shared by several machines a writer's
#: process id is only looked up on its own machine
HOST_TAG = hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]


def writer_tag() -> str:
    """``<pid>-<host>``: who writes a temporary file, for :func:`sweep_stale_temp_files`."""
    return f"{os.getpid()}-{HOST_TAG}"


#: a temporary file without a process id (older macrolab) is stale after this long
UNTAGGED_TEMP_STALE_S = 3600.0


def process_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine (ours or another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def sweep_stale_temp_files(folder: str | os.PathLike[str], name: str | None = None) -> list[Path]:
    """Remove the temporary files that killed writers left in ``folder`` (of ``name`` only if
    given): those whose writer process is gone, or untagged ones older than an hour."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = _TEMP_NAME.match(entry.name)
        if match is None or (name is not None and match["name"] != name):
            continue
        pid = match["pid"]
        if match["host"] not in (None, HOST_TAG):
            continue  # another machine's writer: its process cannot be looked up here
        try:
            if pid is not None:
                if int(pid) == os.getpid() or process_alive(int(pid)):
                    continue
            elif now - entry.stat(follow_symlinks=False).st_mtime < UNTAGGED_TEMP_STALE_S:
                continue
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue  # gone already, or not ours to remove
    return removed


def fingerprint(*parts: Any) -> str:
    """A short stable hash (16 hex digits) of plain values and numpy arrays: the one cache and
    checkpoint key. Plain values hash as their sorted JSON; an array by dtype, shape and bytes."""
    text = json.dumps(parts, sort_keys=True, default=_fingerprint_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _fingerprint_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.ndarray):
        digest = hashlib.sha256(f"{value.dtype}{value.shape}".encode())
        digest.update(np.ascontiguousarray(value).tobytes())
        return f"ndarray:{digest.hexdigest()}"
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def file_digest(path: str | os.PathLike[str]) -> str:
    """The first 16 hex digits of a file's SHA-256 (a dataset's digest)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


@contextlib.contextmanager
def file_lock(path: str | os.PathLike[str]) -> Iterator[None]:
    """An exclusive lock on ``path`` (created with its folder), held for the block; other
    processes wait. The lock file stays: removing it would race with a waiting process."""
    import fcntl

    lock = Path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def locked_elsewhere(path: str | os.PathLike[str]) -> bool:
    """True when another process holds :func:`file_lock` on ``path`` now (a look, not a wait:
    the lock is not kept)."""
    import fcntl

    lock = Path(path)
    if not lock.is_file():
        return False
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
    return False


def resolve_package_path(text: str) -> Path:
    """A path from config: ``pkg://package/relative`` inside an installed package, else a file
    path (``~`` expanded). Raises ``ModuleNotFoundError`` for an unknown package."""
    if text.startswith("pkg://"):
        from importlib import resources

        package, _, relative = text.removeprefix("pkg://").partition("/")
        return Path(str(resources.files(package).joinpath(relative)))
    return Path(text).expanduser()


def jsonable(value: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays, paths and tuples converted, and a float
    that is not finite as ``None`` (JSON has no NaN)."""
    import numpy as np

    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def columns_csv(columns: Mapping[str, Any]) -> str:
    """Equal-length numeric columns (a driven path, a curve) as CSV text, 6 significant digits."""
    import numpy as np

    names = list(columns)
    lines = [",".join(names)]
    for row in zip(*(np.asarray(columns[c]) for c in names), strict=True):
        lines.append(",".join(f"{float(v):.6g}" for v in row))
    return "\n".join(lines) + "\n"


def with_file_name(error: OSError, path: str | os.PathLike[str]) -> OSError:
    """``error`` naming ``path`` if it names no file (``write()``'s ENOSPC/EFBIG do not)."""
    if error.filename is None and error.errno is not None:
        return OSError(error.errno, error.strerror or os.strerror(error.errno), os.fspath(path))
    return error


def atomic_write_bytes(path: str | os.PathLike[str], write: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then move it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_temp_files(path.parent)
    fd, temp = tempfile.mkstemp(
        prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp", dir=path.parent
    )
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temp, 0o666 & ~_umask())  # mkstemp makes it private; a file is made 0666 - umask
        os.replace(temp, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        if isinstance(error, OSError) and error.filename is None:
            raise with_file_name(error, path) from None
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
