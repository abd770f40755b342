"""The hostile corpus: every broken or hostile file is refused in one line, never loaded.

The files are made by ``make_corpus.py`` (beside this file) at each run, checked in-process
with the loaders the apps call, and a few through the installed commands as a user runs them
(one ``error:`` line on stderr, exit 2, nothing left behind). The tally is printed at the end.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import TALLY
from .make_corpus import check_corpus, make_corpus, tally


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile")
    return out, make_corpus(out)


def test_every_file_of_the_corpus_is_refused_in_one_line(corpus):
    out, files = corpus
    outcomes = check_corpus(out, files)
    TALLY.append(tally(outcomes))
    wrong = {
        f"{loader}/{name}": outcome
        for loader, by_file in outcomes.items()
        for name, outcome in by_file.items()
        if not outcome.startswith("refused: ")
    }
    assert not wrong, wrong
    assert sum(len(paths) for paths in files.values()) >= 80
    for by_file in outcomes.values():
        for outcome in by_file.values():
            assert "\n" not in outcome and len(outcome) < 700


def _command(args, cwd):
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    ("loader", "name", "command", "expected"),
    [
        ("library", "int_5001_digits.json", "macrolab.apps.train library={}", "5,001 digits"),
        ("primitive_csv", "race_2_31.csv", "macrolab.apps.generate input={}", "is too large"),
        (
            "tracking_store",
            "truncated.db",
            "macrolab.apps.report tracking.uri=sqlite:///{}",
            "move it aside",
        ),
    ],  # fmt: skip
)
def test_the_commands_say_one_line_and_leave_nothing(corpus, tmp_path, loader, name, command,
                                                     expected):  # fmt: skip
    out, _ = corpus
    path = Path(out) / loader / name
    module, *args = command.format(path).split()
    done = _command([module, *args], cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], done.stderr
    assert list(tmp_path.iterdir()) == []
