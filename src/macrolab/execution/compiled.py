"""Compiled fast path (numba): executor + learner + built-in simulator, no Python per tick.

(Being written: waits for the built-in simulator's compiled API.)
"""

from __future__ import annotations

from typing import Any


def unsupported_reason(setup: Any) -> str | None:
    """Why the compiled path cannot run this setup, or None when it can."""
    return "the built-in simulator's compiled API is not available yet"


class CompiledRunner:
    name = "compiled"

    def __init__(self, setup: Any) -> None:
        raise NotImplementedError
