"""Fuzzing every loader: any bytes give a valid object or one MacrolabError, never a traceback.

Two strategies per loader: arbitrary bytes, and a valid file with bytes changed, cut or
inserted (which reaches the field checks behind the parser). The loaders are called as the
apps call them; a MacrolabError is what the apps print as one ``error:`` line.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from macrolab.demonstrations.demofile import load_demo
from macrolab.errors import MacrolabError
from macrolab.execution.checkpoint import check_against, load_checkpoint, restore_rng
from macrolab.generation.library import MacroLibrary
from macrolab.generation.primitive_csv import read_primitive_csv

from .make_corpus import train_corridor

FUZZ = settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

VALID_LIBRARY = json.dumps(
    {
        "format": "macrolab-macro-library",
        "schema_version": 1,
        "movement_names": ["steer", "accel", "brake"],
        "metadata": {"seed": 1},
        "macros": [
            {
                "name": "a",
                "primitives": [
                    [0.5, 1, 0, 100],
                    {"steer": 0, "accel": 0, "brake": 1, "duration_ms": 40},
                ],
            },  # fmt: skip
            {"primitives": [[-1, 0, 0, 20]], "provenance": {"race": 0}},
        ],
    }
).encode()
VALID_YAML = b"""format: macrolab-macro-library
schema_version: 1
units: device
macros:
  - name: left
    primitives: [[60, 75, 50, 300], [50, 100, 50, 100]]
"""
VALID_DEMO = (
    b"# macrolab-demo 1\n"
    b'# {"format": "macrolab-demo", "version": 1, "dt_ms": 20, "track_length_m": 50.0, '
    b'"movement_names": ["steer", "accel", "brake"], "races": [{"n_ticks": 2, '
    b'"lap_times_s": [1.5], "finished": true, "start": {"x": 0.0}}]}\n'
    b"race,t_ms,steer,accel,brake,x,lap\n0,0,0,1,0,0.5,0\n0,20,0.5,1,0,1.0,0\n"
)
VALID_CSV = (
    b"race,steer,accel,brake,duration_ms\n0,0.0,0.84,0.0,680\n0,0.03,0.42,0.0,240\n1,0,0,1,20\n"
)


def mutated(valid: bytes):
    """A valid file with a few bytes replaced, removed or inserted, or cut short."""

    @st.composite
    def strategy(draw):
        data = bytearray(valid)
        for _ in range(draw(st.integers(1, 4))):
            at = draw(st.integers(0, max(0, len(data) - 1)))
            action = draw(st.sampled_from(["replace", "delete", "insert", "cut"]))
            byte = draw(st.sampled_from(list(b"0123456789-.eE[]{},:\"' \n\x00\xff") + [0x80]))
            if action == "replace" and data:
                data[at] = byte
            elif action == "delete" and data:
                del data[at]
            elif action == "insert":
                data[at:at] = bytes([byte]) * draw(st.sampled_from([1, 2, 400]))
            else:
                del data[at:]
        return bytes(data)

    return strategy()


def loads_or_refuses(call, data: bytes, suffix: str):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"file{suffix}"
        path.write_bytes(data)
        try:
            return call(path)
        except MacrolabError as error:
            assert "\n" not in " ".join(str(error).split())
            return None


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
@FUZZ
@given(data=st.binary(max_size=600))
def test_library_any_bytes(suffix, data):
    loads_or_refuses(MacroLibrary.load, data, suffix)


@FUZZ
@given(data=st.one_of(mutated(VALID_LIBRARY), mutated(VALID_YAML)))
def test_library_mutated(data):
    library = loads_or_refuses(MacroLibrary.load, data, ".yaml" if data[:1] == b"f" else ".json")
    if library is not None:
        assert len(library) > 0 and all(m.total_ms > 0 for m in library.macros)


@FUZZ
@given(data=st.one_of(st.binary(max_size=600), mutated(VALID_DEMO)))
def test_demo_any_bytes_or_mutated(data):
    demo = loads_or_refuses(load_demo, data, ".csv")
    if demo is not None:
        assert all(np.isfinite(race.movements).all() for race in demo.races)


@FUZZ
@given(data=st.one_of(st.binary(max_size=400), mutated(VALID_CSV)))
def test_primitive_csv_any_bytes_or_mutated(data):
    primitives = loads_or_refuses(read_primitive_csv, data, ".csv")
    if primitives is not None:
        assert (primitives.duration_ms > 0).all() and (primitives.race >= 0).all()


@pytest.fixture(scope="module")
def checkpoint_base(tmp_path_factory):
    """A real checkpoint and the arrays its config expects (from the run that wrote it)."""
    out = tmp_path_factory.mktemp("fuzz_checkpoint")
    result = train_corridor(out / "run")
    path = out / "run" / "checkpoint.npz"
    checkpoint = load_checkpoint(path)
    from macrolab.execution.training import Curves

    expected = {
        "q": np.zeros_like(result.q),
        "visits": np.zeros_like(result.visits),
        **Curves.empty(checkpoint.episode, result.q.shape[1]).arrays(),
    }
    return path.read_bytes(), expected, result.episodes, result.q.shape[1]


def _load_whole(path: Path, expected, episodes: int, n_macros: int):
    checkpoint = load_checkpoint(path)
    check_against(path, checkpoint, expected, episodes=episodes, n_macros=n_macros)
    restore_rng(path, np.random.default_rng(0), checkpoint.rng_state)
    return checkpoint


@FUZZ
@given(data=st.data())
def test_checkpoint_any_bytes_or_mutated(checkpoint_base, data):
    valid, expected, episodes, n_macros = checkpoint_base
    raw = data.draw(st.one_of(st.binary(max_size=600), mutated(valid)))
    loads_or_refuses(lambda p: _load_whole(p, expected, episodes, n_macros), raw, ".npz")
