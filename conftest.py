"""What lets the suite run on several pytest-xdist workers at once (``--numprocesses=auto`` in
``[tool.pytest.ini_options]``); a root conftest, so loaded whatever path pytest is given.

Tests that must not overlap share an ``xdist_group`` (``--dist loadgroup``: one worker runs a
whole group): the TORCS tests (they compare the machine's ``torcs-bin`` processes before and
after) and the tests of an expensive module-scoped fixture, the main-job multirun of
``tests/experiment/test_main_job.py`` (so it runs once, not once per worker). Every other shared resource is already per process or safe to share:
``tmp_path`` folders, free ports, MLflow's template database (made under a lock, renamed into
place), numba's cache (:func:`macrolab.compiling.lock_cache_index`).

It also sets hypothesis's profile for the whole suite (below).

The order matters in a fresh clone, where numba compiles each kernel in the first process that
needs it: the main-job multirun (four jobs at once, each a fresh interpreter) must come after
the in-process tests that compile and cache the kernels, as in the collection order, not first
(``--no-loadscope-reorder``; xdist would otherwise start the largest groups first and the four
jobs compile every kernel at once). The TORCS tests, long and independent of that cache, start
first instead (:func:`pytest_collection_modifyitems`), so no worker waits on them at the end.
"""

from __future__ import annotations

import os
from typing import Any

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run (a suite that passes passes again, and CI
# cannot fail on a new draw) and have no time limit per example (a loaded machine is not a
# failure). MACROLAB_HYPOTHESIS_PROFILE=explore draws new examples each run, to look for bugs.
settings.register_profile("repeatable", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("MACROLAB_HYPOTHESIS_PROFILE", "repeatable"))


def pytest_addoption(parser: pytest.Parser, pluginmanager: pytest.PytestPluginManager) -> None:
    """Without pytest-xdist (``-p no:xdist``, or not installed) nothing would define the ini's
    ``--numprocesses`` and ``--dist`` and pytest would refuse to start: define them as no-ops
    then (pytest reserves ``-n`` to its plugins; ``-n 0`` needs xdist)."""
    if pluginmanager.has_plugin("xdist"):
        return
    group = parser.getgroup("xdist", "without pytest-xdist (ignored: one process)")
    group.addoption("--numprocesses", dest="numprocesses", default=None, help="ignored")
    group.addoption("--dist", dest="dist", default="no", help="ignored")
    group.addoption("--no-loadscope-reorder", action="store_true", help="ignored")


#: the xdist groups started first (see the module's docstring)
FIRST_GROUPS = frozenset({"torcs"})


@pytest.hookimpl(trylast=True)  # after the conftests that add the groups' marks
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """On an xdist worker, the tests of :data:`FIRST_GROUPS` first; otherwise the collection
    order (the same on every worker, as xdist requires)."""
    if not hasattr(config, "workerinput"):
        return

    def first(item: pytest.Item) -> bool:
        marks = item.iter_markers("xdist_group")
        return any(mark.args[:1] and mark.args[0] in FIRST_GROUPS for mark in marks)

    items[:] = sorted(items, key=lambda item: not first(item))


def pytest_configure(config: pytest.Config) -> None:  # noqa: ARG001
    from macrolab.compiling import lock_cache_index

    lock_cache_index()  # numba's cache index across workers (macrolab's kernels call it too)


#: Terminal-summary sections sent by the xdist workers (whose own terminal is not shown): a
#: conftest puts ``[title, text]`` pairs in ``config.workeroutput["terminal_summary"]``.
_WORKER_SUMMARIES: list[tuple[str, str]] = []


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:  # noqa: ARG001
    _WORKER_SUMMARIES.extend((t, x) for t, x in node.workeroutput.get("terminal_summary", []))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    for title, text in _WORKER_SUMMARIES:
        terminalreporter.write_sep("-", title)
        terminalreporter.write_line(text)
