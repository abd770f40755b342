"""The hostile corpus's tally, printed at the end of the test run (CI shows it)."""

from __future__ import annotations

TALLY: list[str] = []


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # noqa: ARG001
    for text in TALLY:
        terminalreporter.write_sep("-", "hostile corpus (tests/hostile/make_corpus.py)")
        terminalreporter.write_line(text)
