"""One line on stderr the first time a process compiles numba code, so a first run says why
it is slow.

Every kernel is ``cache=True``: numba compiles it once per machine (about 20 s for training,
the simulator and the distances) and later runs load it from ``__pycache__`` in milliseconds.
Numba emits a ``numba:compile`` event only for a real compilation, not for a load from its
cache, so a warm run prints nothing. Modules that define kernels call :func:`announce`, which
also makes numba's cache safe for processes that compile at once (:func:`lock_cache_index`).
"""

from __future__ import annotations

import sys
from typing import Any

MESSAGE = "compiling (first run only): numba compiles macrolab's kernels once and caches them"

_state = {"installed": False, "said": False}


def lock_cache_index() -> None:
    """Serialise numba's update of a kernel's cache index across processes.

    numba writes each cache file atomically (a temporary file, then ``os.replace``), but adds
    a signature to a kernel's index by reading the index, taking the first free data-file
    number and writing the index back: two processes compiling new signatures of one kernel at
    once (the main job's workers, or pytest-xdist's, in a fresh clone) could both take number
    N, leaving one signature's index entry on the other's machine code (13 of 80 entries in
    ``tests/test_parallel_suite.py`` without the lock). A lock beside the index, held across
    that read and write, makes each update see the one before. This wraps a numba internal
    (``IndexDataCacheFile.save``, numba 0.6x); the test fails if numba changes it.
    """
    from numba.core import caching

    from macrolab.files import file_lock

    save = caching.IndexDataCacheFile.save
    if getattr(save, "macrolab_locked", False):
        return

    def locked_save(self: Any, key: Any, data: Any) -> None:
        with file_lock(self._index_path + ".lock"):
            save(self, key, data)

    locked_save.macrolab_locked = True  # type: ignore[attr-defined]
    caching.IndexDataCacheFile.save = locked_save


def announce() -> None:
    """Install (once per process) the listener that prints :data:`MESSAGE` at the first
    compilation, and the lock of :func:`lock_cache_index`."""
    if _state["installed"]:
        return
    lock_cache_index()
    from numba.core import event

    class _FirstCompilation(event.Listener):
        def on_start(self, ev: Any) -> None:
            if not _state["said"]:
                _state["said"] = True
                print(MESSAGE, file=sys.stderr, flush=True)

        def on_end(self, ev: Any) -> None:
            return None

    event.register("numba:compile", _FirstCompilation())
    _state["installed"] = True
