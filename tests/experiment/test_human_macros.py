"""The reconstructed human-defined library: counts, construction rule, shipped file."""

from __future__ import annotations

import numpy as np

from macrolab.experiment.human_macros import (
    TABLE_1,
    shipped_library_path,
    table1_library,
    table1_macros,
    table1_yaml_text,
)
from macrolab.generation.library import MacroLibrary
from macrolab.units import device_to_normalised, expand_to_ticks


def test_table1_is_the_papers_table():
    rows = {p.name: (p.steer, p.accel, p.brake, p.duration_ms) for p in TABLE_1}
    assert len(rows) == 12
    for i, d in zip((1, 4, 7), (1500, 1000, 500), strict=True):
        for j, w in enumerate((40, 50, 60)):
            assert rows[f"a{i + j}"] == (w, 80, 40, d)
    for j, w in enumerate((40, 50, 60)):
        assert rows[f"a{10 + j}"] == (w, 40, 80, 500)


def test_forty_macros_28_accelerating_12_decelerating():
    macros = table1_macros()
    assert len(macros) == 40
    assert sum(m.kind == "accelerating" for m in macros) == 28
    assert sum(m.kind == "decelerating" for m in macros) == 12


def test_each_macro_repeats_one_table1_primitive_and_no_two_are_the_same():
    library = table1_library()
    ticks = set()
    for macro in library.macros:
        source = next(p for p in TABLE_1 if p.name == macro.provenance["table1_primitive"])
        expected = np.asarray(device_to_normalised(source.steer, source.accel, source.brake))
        assert np.allclose(macro.movements, expected[None, :])
        assert (macro.duration_ms == source.duration_ms).all()
        assert len(macro) == macro.provenance["repetitions"]
        series = expand_to_ticks(macro.movements, macro.duration_ms)
        ticks.add(series.tobytes())
    assert len(ticks) == 40  # no duplicate tick series


def test_shipped_file_is_the_reconstruction():
    assert shipped_library_path().read_text() == table1_yaml_text()
    loaded = MacroLibrary.load(shipped_library_path())
    built = table1_library()
    assert loaded.movement_names == built.movement_names
    for a, b in zip(loaded.macros, built.macros, strict=True):
        assert a.name == b.name
        assert np.array_equal(a.movements, b.movements)
        assert np.array_equal(a.duration_ms, b.duration_ms)
        assert a.provenance == b.provenance
