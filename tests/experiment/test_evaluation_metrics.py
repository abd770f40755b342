"""The evaluation metrics and the library beam search, on real inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.execution.library_search import (
    beam_search_section_time,
    best_beam_search,
    cell_search_section_time,
    library_allows,
)
from macrolab.experiment.human_macros import table1_library
from macrolab.experiment.pipeline import (
    SectionReference,
    lateral_deviation_m,
    library_beam_search,
    zigzag_per_s,
)
from macrolab.generation.library import Macro, MacroLibrary


def _reference(lateral: np.ndarray) -> SectionReference:
    grid = np.arange(len(lateral), dtype=np.float64)
    return SectionReference(np.array([15.0]), np.array([]), True, grid, lateral, [], 0.0)


@given(st.integers(2, 40), st.floats(0.5, 5.0))
@settings(max_examples=30, deadline=None)
def test_zigzag_counts_reversals_per_second(reversals, seconds):
    ticks = (reversals + 1) * 10
    time_s = np.linspace(0.0, seconds, ticks)
    steer = np.repeat([0.3 if i % 2 == 0 else -0.3 for i in range(reversals + 1)], 10)
    assert np.isclose(zigzag_per_s(steer, time_s, 0.05), reversals / seconds)
    # Wiggles inside the dead band are not reversals.
    assert zigzag_per_s(steer * 0.1, time_s, 0.05) == 0.0


@given(st.floats(-5.0, 5.0))
@settings(max_examples=30, deadline=None)
def test_lateral_deviation_of_a_shifted_path_is_the_shift(shift):
    reference = _reference(np.sin(np.arange(101) / 10.0))
    progress = np.linspace(0.0, 100.0, 400)
    path = {"progress_m": progress, "lateral_m": np.sin(progress / 10.0) + shift}
    assert np.isclose(lateral_deviation_m(path, reference), abs(shift), atol=2e-3)


def test_lateral_deviation_covers_only_the_driven_stretch():
    reference = _reference(np.concatenate([np.zeros(51), np.full(50, 9.0)]))
    path = {"progress_m": np.linspace(0.0, 50.0, 100), "lateral_m": np.zeros(100)}
    assert lateral_deviation_m(path, reference) == 0.0


SHORT_SECTION = {"name": "track_driving", "start_m": 0.0, "end_m": 150.0}


def _drive(env, library, macros) -> dict:
    """Run a macro sequence on the env from its reset; the last step's info."""
    movements, ticks, offsets = library.packed()
    env.reset(seed=0)
    info = {}
    for k in macros:
        for p in range(offsets[k], offsets[k + 1]):
            for _ in range(int(ticks[p])):
                _, _, terminated, truncated, info = env.step(movements[p])
                if terminated or truncated:
                    break
            if info.get("finished"):
                break
    return info


@pytest.mark.parametrize(
    "search",
    [
        lambda env, library: beam_search_section_time(env, library, width=8),
        lambda env, library: cell_search_section_time(env, library),
    ],
    ids=["beam", "cells"],
)
def test_a_search_finds_a_finish_that_the_env_reproduces(search):
    env = registry.build("simulator", SHORT_SECTION)
    library = table1_library()
    found = search(env, library)
    assert found is not None and found.section_time_s is not None and found.macros
    info = _drive(env, library, found.macros)
    assert info["finished"] and np.isclose(info["section_time_s"], found.section_time_s)


def test_a_stationary_search_runs_one_macro_per_learner_state():
    """With ``state_code`` the beam keeps only sequences a policy over those states can drive."""
    from macrolab.execution.executor import MacroExecutor, pack_for_simulator
    from macrolab.execution.library_search import learner_state_code

    env = registry.build("simulator", SHORT_SECTION)
    library = table1_library()
    features = {"progress_frac": {"low": 0.0, "high": 1.0, "bins": 4}, "speed_mps": [15.0]}
    grid = registry.build(
        "discretiser", {"name": "grid", "features": features},
        feature_names=env.unwrapped.feature_names, section_length_m=150.0,
    )  # fmt: skip
    found = best_beam_search(env, library, width=8, state_code=learner_state_code(env, grid))
    assert found is not None and found.section_time_s is not None
    macros = pack_for_simulator(library, env.unwrapped.movement_names)
    reward = registry.build("reward", {"name": "progress"}, section_length_m=150.0)
    replay = iter(found.macros)
    record = MacroExecutor(env, macros, grid, reward).run_episode(lambda _s: next(replay))
    assert record.finished and np.isclose(record.section_time_s, found.section_time_s)
    chosen: dict[int, int] = {}
    for decision in record.decisions:
        assert chosen.setdefault(decision.state, decision.macro) == decision.macro
    free = best_beam_search(env, library, width=8)
    assert free.section_time_s <= found.section_time_s  # the constraint can only cost time


def test_the_cell_search_finishes_where_a_beam_loses_every_finishing_state():
    # On the whole paper section a narrow beam keeps only fast states, and none of them makes
    # the first bend; the cell search keeps a slow state per cell and gets round.
    env = registry.build("simulator", {"name": "track_driving", "start_m": 0.0, "end_m": 390.0})
    library = table1_library()
    beam = best_beam_search(env, library, width=2, ghost_mps=[25.0, 35.0])
    assert beam is not None and beam.section_time_s is None
    both = library_allows(env, library, width=2, ghost_mps=[25.0, 35.0])
    assert both is not None and both.method == "cells" and both.section_time_s is not None
    assert both.expanded > beam.expanded
    info = _drive(env, library, both.macros)
    assert info["finished"] and np.isclose(info["section_time_s"], both.section_time_s)
    assert library_allows(env, library, width=2, ghost_mps=[25.0, 35.0], cell=None) == beam


def test_the_faster_search_is_reported():
    env = registry.build("simulator", SHORT_SECTION)
    library = table1_library()
    beam = best_beam_search(env, library, width=6)
    cells = cell_search_section_time(env, library)
    both = library_allows(env, library, width=6)
    faster = beam if beam.section_time_s <= cells.section_time_s else cells  # the beam on a tie
    assert (both.section_time_s, both.macros, both.method) == (
        faster.section_time_s,
        faster.macros,
        faster.method,
    )
    assert both.expanded == beam.expanded + cells.expanded


def test_several_ghost_paces_keep_the_fastest_finish():
    env = registry.build("simulator", SHORT_SECTION)
    library = table1_library()
    single = [beam_search_section_time(env, library, width=6, ghost_mps=g) for g in (15.0, 30.0)]
    best = best_beam_search(env, library, width=6, ghost_mps=[15.0, 30.0])
    times = [f.section_time_s for f in single if f.section_time_s is not None]
    assert best is not None and best.section_time_s == min(times)
    assert best.expanded == sum(f.expanded for f in single)


def test_the_beam_search_is_cached_per_library_and_section(tmp_path):
    env = registry.build("simulator", SHORT_SECTION)
    library = table1_library()
    settings = {"simulator": SHORT_SECTION}
    beam = {"width": 6, "ghost_mps": [20.0, 25.0]}
    first = library_beam_search(env, library, settings, beam, tmp_path)
    cached = list((tmp_path / "beam_search").glob("*.json"))
    assert first is not None and first["section_time_s"] is not None and len(cached) == 1
    assert library_beam_search(env, library, settings, beam, tmp_path) == first
    other = {"simulator": {**SHORT_SECTION, "end_m": 120.0}}
    library_beam_search(registry.build("simulator", other["simulator"]), library, other, beam,
                        tmp_path)  # fmt: skip
    assert len(list((tmp_path / "beam_search").glob("*.json"))) == 2


def test_a_search_held_by_another_job_is_left_for_later_not_waited_for(tmp_path):
    from macrolab.experiment.pipeline import SEARCH_BUSY
    from macrolab.files import file_lock

    env = registry.build("simulator", SHORT_SECTION)
    library, settings = table1_library(), {"simulator": SHORT_SECTION}
    beam = {"width": 6, "ghost_mps": [20.0]}
    first = library_beam_search(env, library, settings, beam, tmp_path)
    (lock,) = (tmp_path / "beam_search").glob("*.lock")
    for cached in (tmp_path / "beam_search").glob("*.json"):
        cached.unlink()
    with file_lock(lock):  # another job searching this library now (its own lock handle)
        assert library_beam_search(env, library, settings, beam, tmp_path, wait=False) is (
            SEARCH_BUSY
        )
    # once it is free, the same call searches (or reads) as a waiting one would
    assert library_beam_search(env, library, settings, beam, tmp_path, wait=False) == first


@pytest.mark.parametrize(
    "beam, message",
    [
        ({"ghost_mps": []}, "ghost_mps"),
        ({"ghost_mps": [20.0, -1.0]}, "ghost_mps"),
        ({"ghost_mps": "fast"}, "ghost_mps"),
        ({"width": 0}, "evaluation.beam_search.width"),
        ({"cell": [8.0, 4.0]}, "evaluation.beam_search.cell"),
        ({"cell": [8.0, 0.0, 4.0]}, "evaluation.beam_search.cell"),
        ({"cell": "fine"}, "evaluation.beam_search.cell"),
        ({"widht": 40}, "unknown key evaluation.beam_search.'widht'"),
    ],
)
def test_bad_beam_settings_are_refused_in_one_line(tmp_path, beam, message):
    env = registry.build("simulator", SHORT_SECTION)
    with pytest.raises(ConfigError, match=message):
        library_beam_search(env, table1_library(), {"simulator": SHORT_SECTION}, beam, tmp_path)
    assert not (tmp_path / "beam_search").exists() or not any(
        (tmp_path / "beam_search").glob("*.json")
    )


def test_a_library_that_cannot_finish_stops_once_the_car_gets_no_further():
    env = registry.build("simulator", SHORT_SECTION)
    hold_still = [  # brake, or coast with the wheel turned: the car never leaves the line
        Macro(np.array([[0.0, 0.0, 1.0]], np.float32), np.array([500], np.int32)),
        Macro(np.array([[0.5, 0.0, 0.0]], np.float32), np.array([1500], np.int32)),
    ]
    library = MacroLibrary(("steer", "accel", "brake"), hold_still)
    found = beam_search_section_time(env, library, width=4, patience=5)
    assert found is not None and found.section_time_s is None
    assert found.expanded <= (1 + 5) * 4 * 2  # stopped after 5 decisions without progress
    bounded = beam_search_section_time(env, library, width=4, patience=1000, max_time_s=3.0)
    assert bounded is not None and bounded.expanded <= (3.0 / 0.5 + 1) * 4 * 2  # time limit
    cells = cell_search_section_time(env, library)
    assert cells is not None and cells.section_time_s is None and cells.macros == []
    assert cells.expanded <= 5 * 2  # the car stays in its first cells: each is expanded once
