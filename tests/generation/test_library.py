"""MacroLibrary: provenance, packing, the versioned file (JSON written, JSON/YAML read)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from macrolab.errors import DataFileError
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.distances import Diff, Spans
from macrolab.generation.library import FORMAT_NAME, SCHEMA_VERSION, MacroLibrary
from macrolab.generation.selectors import maximin_select
from macrolab.generation.synthetic import synthetic_driving_primitives
from macrolab.units import ms_to_ticks


@pytest.fixture(scope="module")
def library() -> MacroLibrary:
    primitives = synthetic_driving_primitives(n_races=2, seed=1)
    candidates = generate_candidates(primitives, 1500)
    chosen = maximin_select(Spans.from_candidates(primitives, candidates), Diff(), 12)
    return MacroLibrary.from_candidates(
        primitives,
        candidates,
        chosen,
        selector="maximin",
        distance="diff",
        source="demo.csv",
        metadata={"k": 12},
    )


def test_from_candidates_keeps_primitives_and_provenance(library):
    primitives = synthetic_driving_primitives(n_races=2, seed=1)
    for macro in library.macros:
        p = macro.provenance
        assert set(p) == {"race", "start", "stop", "candidate", "selector", "distance", "source"}
        np.testing.assert_array_equal(macro.movements, primitives.movements[p["start"] : p["stop"]])
        np.testing.assert_array_equal(
            macro.duration_ms, primitives.duration_ms[p["start"] : p["stop"]]
        )
        assert primitives.race[p["start"]] == p["race"] == primitives.race[p["stop"] - 1]


def test_packed_layout(library):
    movements, ticks, offsets = library.packed()
    assert movements.dtype == np.float32 and ticks.dtype == np.int32 and offsets.dtype == np.int64
    assert offsets[0] == 0 and offsets[-1] == len(movements) == len(ticks)
    for k, macro in enumerate(library.macros):
        np.testing.assert_array_equal(movements[offsets[k] : offsets[k + 1]], macro.movements)
        np.testing.assert_array_equal(
            ticks[offsets[k] : offsets[k + 1]], ms_to_ticks(macro.duration_ms)
        )


def test_save_load_round_trip_is_exact(library, tmp_path):
    path = tmp_path / "lib.json"
    library.save(path)
    document = json.loads(path.read_text())
    assert document["format"] == FORMAT_NAME and document["schema_version"] == SCHEMA_VERSION
    back = MacroLibrary.load(path)
    assert back.movement_names == library.movement_names and back.metadata == library.metadata
    for a, b in zip(library.macros, back.macros, strict=True):
        np.testing.assert_array_equal(a.movements, b.movements)
        np.testing.assert_array_equal(a.duration_ms, b.duration_ms)
        assert a.provenance == b.provenance
    assert [p.name for p in tmp_path.iterdir()] == ["lib.json"]


HAND_WRITTEN = """\
format: macrolab-macro-library
schema_version: 1
movement_names: [steer, accel, brake]
macros:
  - name: left-and-go
    primitives:
      - {steer: 1.0, accel: 0.6, brake: 0.0, duration_ms: 1500}
      - [0.0, 0.6, 0.0, 500]
  - primitives: [[0, 0, 1, 250]]
"""


def test_hand_written_yaml_both_primitive_forms(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(HAND_WRITTEN)
    library = MacroLibrary.load(path)
    assert len(library) == 2 and library.macros[0].name == "left-and-go"
    np.testing.assert_array_equal(
        library.macros[0].movements, np.float32([[1, 0.6, 0], [0, 0.6, 0]])
    )
    np.testing.assert_array_equal(library.macros[0].duration_ms, [1500, 500])


def test_device_units_convert_to_normalised(tmp_path):
    path = tmp_path / "device.yaml"
    path.write_text(
        HAND_WRITTEN.replace("schema_version: 1", "schema_version: 1\nunits: device")
        .replace(
            "macros:\n", "macros:\n  - primitives: [[60, 80, 40, 500], [40, 40, 80, 500]]\n", 1
        )
        .split("  - name:")[0]
    )
    library = MacroLibrary.load(path)
    np.testing.assert_allclose(library.macros[0].movements, [[1, 0.6, 0], [-1, 0, 0.6]], atol=1e-6)


def test_the_shipped_human_defined_library_loads():
    path = Path(__file__).parents[2] / "conf" / "macro_libraries" / "human_table1.yaml"
    if not path.exists():
        pytest.skip("human_table1.yaml not in this checkout")
    assert len(MacroLibrary.load(path)) == 40


DEVICE_HEAD = HAND_WRITTEN.split("  - name:")[0].replace(
    "schema_version: 1", "schema_version: 1\nunits: device"
)
BAD_LIBRARIES = {
    "not-json": ('{"format": ', "not valid JSON"),
    "not-yaml": ("format: [unclosed\n", "not valid YAML"),
    "other-format": (HAND_WRITTEN.replace(FORMAT_NAME, "my-macros"), "format is 'my-macros'"),
    "no-version": (HAND_WRITTEN.replace("schema_version: 1\n", ""), "schema_version is None"),
    "future-version": (
        HAND_WRITTEN.replace("schema_version: 1", "schema_version: 2"),
        "reads schema_version 1",
    ),
    "no-macros": (
        HAND_WRITTEN.split("macros:")[0] + "macros: []\n",
        "macros must be a non-empty list",
    ),
    "missing-movement": (
        HAND_WRITTEN.replace("brake: 0.0, duration_ms: 1500", "duration_ms: 1500"),
        "macros[0].primitives[0]: missing brake",
    ),
    "short-list": (
        HAND_WRITTEN.replace("[0.0, 0.6, 0.0, 500]", "[0.0, 0.6, 500]"),
        "macros[0].primitives[1] has 3 values",
    ),
    "text-value": (
        HAND_WRITTEN.replace("accel: 0.6", "accel: lots"),
        "macros[0].primitives[0].accel is 'lots'",
    ),
    "nan": (HAND_WRITTEN.replace("accel: 0.6", "accel: .nan"), "expected a finite number"),
    "zero-duration": (
        HAND_WRITTEN.replace("250]", "0]"),
        "macros[1].primitives[0].duration_ms is 0",
    ),
    "out-of-range": (
        HAND_WRITTEN.replace("steer: 1.0", "steer: 2.5"),
        "steer 2.5 is outside its range",
    ),
    "huge-duration": (
        HAND_WRITTEN.replace("250]", "1000000000000]"),
        "macros[1].primitives[0].duration_ms 1000000000000 is too large",
    ),
    "device-pedal-out-of-range": (
        DEVICE_HEAD + "  - primitives: [[50, 120, 40, 250]]\n",
        "macros[0].primitives[0].accel 120 is outside the device scale's range [0, 100]",
    ),
    "device-steer-out-of-range": (
        DEVICE_HEAD + "  - primitives: [[75, 80, 40, 250]]\n",
        "macros[0].primitives[0].steer 75 is outside the device scale's range [40, 60]",
    ),
    "unknown-key": (HAND_WRITTEN.replace("  - name: left", "  - nmae: left"), "unknown key 'nmae'"),
    "empty-primitives": (
        HAND_WRITTEN.replace("[[0, 0, 1, 250]]", "[]"),
        "macros[1].primitives must be a non-empty list",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_LIBRARIES), ids=sorted(BAD_LIBRARIES))
def test_bad_library_files_fail_with_one_clear_line(tmp_path, case):
    text, problem = BAD_LIBRARIES[case]
    path = tmp_path / ("lib.json" if case == "not-json" else "lib.yaml")
    path.write_text(text)
    with pytest.raises(DataFileError) as caught:
        MacroLibrary.load(path)
    assert str(caught.value).startswith(str(path)) and problem in str(caught.value), str(
        caught.value
    )
    assert "\n" not in str(caught.value)


def test_missing_library_file(tmp_path):
    with pytest.raises(DataFileError, match="no such file"):
        MacroLibrary.load(tmp_path / "none.json")
