"""Atomic output files: the old file or the new one, never a part, and no temp left over."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from macrolab.files import atomic_save_figure, atomic_write_bytes, atomic_write_text


def test_text_is_written_byte_for_byte(tmp_path: Path) -> None:
    path = atomic_write_text(tmp_path / "sub" / "a.csv", "x,y\r\n1,2\n")
    assert path.read_bytes() == b"x,y\r\n1,2\n"


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    path = tmp_path / "a.bin"
    path.write_bytes(b"old")

    def fail_halfway(handle) -> None:
        handle.write(b"new, partly")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write_bytes(path, fail_halfway)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_figure_is_a_png(tmp_path: Path) -> None:
    figure, axes = plt.subplots()
    axes.plot([0, 1], [1, 0])
    path = atomic_save_figure(tmp_path / "f.png", figure, dpi=50)
    plt.close(figure)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_written_file_has_the_usual_permissions(tmp_path: Path) -> None:
    """0666 minus the umask, like any file the user's programs write (mkstemp's are 0600)."""
    import os

    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "shared.txt", "x")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644
