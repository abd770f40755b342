"""The hostile corpus's tally, printed at the end of the test run (CI shows it)."""

from __future__ import annotations

TALLY: list[str] = []
TITLE = "hostile corpus (tests/hostile/make_corpus.py)"


def pytest_sessionfinish(session):
    """On an xdist worker, hand the tally to the controller (the root conftest.py prints it)."""
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:
        workeroutput.setdefault("terminal_summary", []).extend([TITLE, text] for text in TALLY)


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # noqa: ARG001
    if hasattr(config, "workeroutput"):
        return  # an xdist worker: sent to the controller above
    for text in TALLY:
        terminalreporter.write_sep("-", TITLE)
        terminalreporter.write_line(text)
