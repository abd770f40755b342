"""Hostile and broken track files are refused in one line and read nothing they should not.

The files in ``hostile/`` are made by ``make_hostile_tracks.py`` (which also says what each
refusal must say); external entities, entity bombs, ``..`` escapes, URLs, bad numbers.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from macrolab.errors import DataFileError, user_error_message
from macrolab.tracks import load_track

HERE = Path(__file__).parent
_spec = importlib.util.spec_from_file_location("make_hostile", HERE / "make_hostile_tracks.py")
assert _spec is not None and _spec.loader is not None
make_hostile = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_hostile)
FILES: dict[str, tuple[str, str | tuple[str, ...]]] = make_hostile.FILES


def test_committed_files_are_what_the_script_makes() -> None:
    committed = sorted(p.name for p in (HERE / "hostile").glob("*.xml"))
    assert committed == sorted(FILES)
    for name, (text, _) in FILES.items():
        assert (HERE / "hostile" / name).read_text(encoding="utf-8") == text, name


@pytest.mark.parametrize("name", sorted(FILES))
def test_hostile_file_is_refused_in_one_line(name: str) -> None:
    with pytest.raises(DataFileError) as caught:
        load_track(HERE / "hostile" / name)
    line = user_error_message(caught.value)
    assert "\n" not in line and line.startswith("error: ") and name in line
    expected = FILES[name][1]
    assert any(f in line for f in ((expected,) if isinstance(expected, str) else expected)), line
    assert "root:" not in line and len(line) < 400


def test_symlink_out_of_the_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "surfaces.xml").symlink_to("/etc/passwd")
    track = tmp_path / "track.xml"
    track.write_text(
        make_hostile.stadium(
            '<!ENTITY s SYSTEM "surfaces.xml">', body='<section name="S">&s;</section>'
        )
    )
    with pytest.raises(DataFileError, match="resolves outside the track's folder"):
        load_track(track)


def test_entities_in_the_track_folder_are_read(tmp_path: Path) -> None:
    (tmp_path / "names.xml").write_text(
        '<section name="Header2"><attstr name="x" val="y"/></section>'
    )
    track = tmp_path / "track.xml"
    track.write_text(
        make_hostile.stadium(
            '<!ENTITY n SYSTEM "names.xml">\n<!ENTITY who "Someone">',
            name="&who;",
            body="&n;",
        )
    )
    loaded = load_track(track)
    assert loaded.name == "Someone"
    assert loaded.length_m == pytest.approx(200 + 100 * 3.141592653589793)


def test_command_line_says_one_line_and_prints_no_file() -> None:
    """``python -m macrolab.tracks`` on an XXE file: exit 2, one ``error:`` line, nothing else."""
    result = subprocess.run(
        [sys.executable, "-m", "macrolab.tracks", str(HERE / "hostile" / "xxe_passwd_name.xml")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: ")
    assert "root:" not in result.stderr


def test_closed_pipe_ends_quietly() -> None:
    """``python -m macrolab.tracks <track> | head -1`` prints no BrokenPipeError traceback."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "macrolab.tracks",
            str(HERE.parent / "simulators" / "fixtures" / "stadium_units.xml"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert process.stdout is not None and process.stderr is not None
    first = process.stdout.readline()
    process.stdout.close()  # as head does after its lines
    stderr = process.stderr.read().decode()
    process.wait(timeout=120)
    assert first.startswith(b"Stadium")
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr
