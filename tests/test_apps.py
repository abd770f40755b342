"""Every command-line app: a user mistake is one line, exit 2, and leaves no run folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

APPS = {
    "main": ["k=-1", "hydra.mode=RUN"],
    "generate": ["k=0"],
    "train": ["library=/no/such/library.json"],
    "record": ["demonstrator=scripted", "demonstrator.skill=abc"],
}


@pytest.mark.parametrize("app", sorted(APPS))
def test_a_refused_run_leaves_nothing_behind(app: str, tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", f"macrolab.apps.{app}", *APPS[app]],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    assert list(tmp_path.rglob("*")) == []
