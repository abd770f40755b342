"""What the root conftest.py does so the suite can run on several pytest-xdist workers."""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _save_many(cache_dir: str, prefix: str, n: int) -> None:
    from numba.core.caching import IndexDataCacheFile

    cache = IndexDataCacheFile(cache_dir, "kernel-1.py311", source_stamp=("stamp", 1))
    for i in range(n):
        cache.save(f"{prefix}{i}", f"machine code of {prefix}{i}")


def test_two_processes_adding_signatures_to_one_numba_index_lose_none(tmp_path):
    """numba's index update is read-add-write; under macrolab.compiling's lock two processes
    adding signatures at once keep every entry, each pointing at its own data file."""
    from numba.core.caching import IndexDataCacheFile

    from macrolab.compiling import lock_cache_index

    lock_cache_index()
    context = multiprocessing.get_context("fork")  # the children inherit this process's numba
    children = [
        context.Process(target=_save_many, args=(str(tmp_path), prefix, 40)) for prefix in "ab"
    ]
    for child in children:
        child.start()
    for child in children:
        child.join(timeout=120)
        assert child.exitcode == 0
    cache = IndexDataCacheFile(str(tmp_path), "kernel-1.py311", source_stamp=("stamp", 1))
    for key in [f"{prefix}{i}" for prefix in "ab" for i in range(40)]:
        assert cache.load(key) == f"machine code of {key}"


def test_the_suite_still_runs_without_xdist():
    """``pyproject.toml`` passes xdist's options; ``-p no:xdist`` must still start."""
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:xdist", "--collect-only", "-q",
         "tests/test_console.py"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "2 tests collected" in done.stdout
