"""One line on stderr the first time a process compiles numba code, so a first run says why
it is slow.

Every kernel is ``cache=True``: numba compiles it once per machine (about 20 s for training,
the simulator and the distances) and later runs load it from ``__pycache__`` in milliseconds.
Numba emits a ``numba:compile`` event only for a real compilation, not for a load from its
cache, so a warm run prints nothing. Modules that define kernels call :func:`announce`.
"""

from __future__ import annotations

import sys
from typing import Any

MESSAGE = "compiling (first run only): numba compiles macrolab's kernels once and caches them"

_state = {"installed": False, "said": False}


def announce() -> None:
    """Install (once per process) the listener that prints :data:`MESSAGE` at the first
    compilation."""
    if _state["installed"]:
        return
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
