"""What the apps show while they work: progress bars on a terminal only, a line per stage.

* :func:`progress_bar` is tqdm with ``disable=None`` when enabled: a bar on a terminal, none when
  stderr is a file or a pipe (a job's log, CI), so no carriage return ever lands in a log.
* :func:`stage` logs one line when a stage ends, with its time, through the package's logger
  (``macrolab.*``), which Hydra writes to the console and to ``<app>.log`` in the run folder.
* :func:`waiting` shows an elapsed-time bar for a step that reports no progress (the library
  search, the report reading MLflow), once it has taken ``after_s``. The first numba compile
  says so in one line of its own (:mod:`macrolab.compiling`).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any

from tqdm.auto import tqdm


def progress_bar(
    iterable: Iterable[Any] | None = None,
    *,
    total: float | None = None,
    desc: str = "",
    unit: str = "it",
    enabled: bool = True,
    delay: float = 2.0,
    leave: bool = False,
    **kwargs: Any,
) -> Any:
    """A tqdm bar on a terminal (after ``delay`` s), nothing in a log file or a pipe."""
    return tqdm(
        iterable,
        total=total,
        desc=desc,
        unit=unit,
        disable=None if enabled else True,  # None: tqdm's "off unless stderr is a terminal"
        delay=delay,
        leave=leave,
        dynamic_ncols=True,
        **kwargs,
    )


@contextlib.contextmanager
def stage(logger: logging.Logger, what: str) -> Iterator[dict[str, Any]]:
    """Log ``<what>: <details> (<seconds> s)`` when the block ends; the block may put a short
    ``details`` text in the yielded dict. A block that raises logs nothing."""
    info: dict[str, Any] = {"details": ""}
    began = time.perf_counter()
    yield info
    info["seconds"] = seconds = time.perf_counter() - began
    details = f"{info['details']} " if info["details"] else ""
    logger.info("%s: %s(%.1f s)", what, details, seconds)


@contextlib.contextmanager
def waiting(
    desc: str, *, after_s: float = 2.0, logger: logging.Logger | None = None
) -> Iterator[None]:
    """A bar that counts the seconds of a block that does not report progress (a compile), shown
    on a terminal once the block has taken ``after_s``; such a long block is also logged."""
    done = threading.Event()
    began = time.perf_counter()

    def tick() -> None:
        if done.wait(after_s):
            return
        bar = progress_bar(total=None, desc=desc, unit="s", delay=0.0,
                           bar_format="{desc}: {elapsed}")  # fmt: skip
        with bar:
            while not done.wait(0.5):
                bar.refresh()

    thread = threading.Thread(target=tick, daemon=True, name=f"waiting: {desc}")
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join(timeout=5)
        seconds = time.perf_counter() - began
        if logger is not None and seconds >= after_s:
            logger.info("%s: %.1f s", desc, seconds)
