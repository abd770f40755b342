"""The scripted human-like driver on the built-in simulator, recorded and collected."""

from __future__ import annotations

import numpy as np
import pytest

from macrolab.demonstrations.collect import collect_demonstrations
from macrolab.demonstrations.demofile import load_demo
from macrolab.demonstrations.statistics import demo_statistics, pedal_alternations
from macrolab.generation.primitive_csv import read_primitive_csv


def test_one_lap_is_driven_like_a_person(one_lap_demo):
    demo, primitives = one_lap_demo.demo, one_lap_demo.primitives
    (race,) = demo.races
    assert race.finished and not race.off_track
    assert len(race.lap_times_s) == 1 and 45.0 < race.lap_times_s[0] < 60.0
    assert np.abs(race.lateral_m).max() < 10.0  # never off the 20 m wide track
    moves = race.movements
    # quantised: wheel in steps of 0.02, pedals in steps of 0.1; never both pedals at once
    np.testing.assert_allclose(moves[:, 0] / 0.02, np.round(moves[:, 0] / 0.02), atol=1e-4)
    np.testing.assert_allclose(moves[:, 1:] / 0.1, np.round(moves[:, 1:] / 0.1), atol=1e-4)
    assert not np.any((moves[:, 1] > 0) & (moves[:, 2] > 0))
    # holds between ~100 ms and 1.5 s; accelerator and brake in alternation
    stats = demo_statistics(primitives, demo)
    assert 100 <= stats.median_hold_ms <= 1500
    assert pedal_alternations(primitives.movements, primitives.movement_names) >= 6
    # many small steering moves even on the straights (s1: 0-100 m, after the start)
    on_straight = (race.distance_m > 30) & (race.distance_m < 95)
    assert len(np.unique(moves[on_straight, 0])) >= 2
    assert 150 <= len(primitives) <= 400


def test_section_time_of_the_whole_lap_is_the_lap_time(one_lap_demo):
    demo = one_lap_demo.demo
    (lap,) = demo.section_times(0.0, 0.0)
    assert lap == pytest.approx(demo.races[0].lap_times_s[0], abs=0.021)
    first, second = demo.section_times(100.0, 331.2), demo.section_times(331.2, 480.0)
    assert first[0] > 0 and second[0] > 0
    assert first[0] + second[0] == pytest.approx(demo.section_times(100.0, 480.0)[0], abs=1e-6)


def test_files_written_are_the_demo_and_the_primitive_csv(one_lap_demo):
    loaded = load_demo(one_lap_demo.demo_path)
    np.testing.assert_array_equal(loaded.races[0].movements, one_lap_demo.demo.races[0].movements)
    assert loaded.metadata["seed"] == 3
    assert loaded.metadata["demonstrator"]["name"] == "scripted"
    assert loaded.metadata["simulator"]["name"] == "track_driving"
    assert loaded.metadata["track"] == "E-Track 5"
    assert loaded.metadata["track_length_m"] == pytest.approx(1621.73, abs=0.01)
    from_csv = read_primitive_csv(one_lap_demo.primitives_path)
    np.testing.assert_array_equal(from_csv.duration_ms, one_lap_demo.primitives.duration_ms)
    np.testing.assert_allclose(from_csv.movements, one_lap_demo.primitives.movements)


def test_reproducible_by_seed_and_resumed_from_the_folder(
    tmp_path, track_driving_cfg, one_lap_demo
):
    section = {**track_driving_cfg}
    demonstrator = {"name": "scripted", "races": 2, "laps": 1, "skill": 0.8}
    a = collect_demonstrations(section, demonstrator, None, 3, tmp_path / "a", progress=False)
    # race 0 is the same as the fixture's (same seed), race 1 differs
    np.testing.assert_array_equal(a.demo.races[0].movements, one_lap_demo.demo.races[0].movements)
    assert not np.array_equal(a.demo.races[1].movements[:2000], a.demo.races[0].movements[:2000])
    again = collect_demonstrations(section, demonstrator, None, 3, tmp_path / "a", progress=False)
    assert again.resumed_races == 2
    np.testing.assert_array_equal(again.primitives.movements, a.primitives.movements)
    for fresh, cached in zip(a.demo.races, again.demo.races, strict=True):  # to the bit
        for name, values in fresh.states.items():
            np.testing.assert_array_equal(values, cached.states[name], err_msg=name)
    # an interrupted (shorter) collection is extended, not re-driven
    one = {**demonstrator, "races": 1}
    collect_demonstrations(section, one, None, 3, tmp_path / "b", progress=False)
    extended = collect_demonstrations(
        section, demonstrator, None, 3, tmp_path / "b", progress=False
    )
    assert extended.resumed_races == 1
    np.testing.assert_array_equal(extended.primitives.movements, a.primitives.movements)
    # another seed is another demonstration: nothing is reused
    other = collect_demonstrations(section, demonstrator, None, 4, tmp_path / "b", progress=False)
    assert other.resumed_races == 0


def test_file_demonstrator_loads_a_demo_file_or_a_primitive_csv(
    tmp_path, track_driving_cfg, one_lap_demo
):
    from_demo = collect_demonstrations(
        track_driving_cfg,
        {"name": "file", "path": str(one_lap_demo.demo_path)},
        {"min_duration_ms": 0},
        0,
        tmp_path / "from_demo",
        progress=False,
    )
    assert from_demo.demo is not None and len(from_demo.primitives) >= len(one_lap_demo.primitives)
    from_csv = collect_demonstrations(
        track_driving_cfg,
        {"name": "file", "path": str(one_lap_demo.primitives_path)},
        None,
        0,
        tmp_path / "from_csv",
        progress=False,
    )
    assert from_csv.demo is None and from_csv.demo_path is None
    np.testing.assert_array_equal(
        from_csv.primitives.duration_ms, one_lap_demo.primitives.duration_ms
    )


def test_section_chosen_by_the_demonstrators_time(one_lap_demo):
    demo = one_lap_demo.demo
    end = demo.section_end_for(50.0, 15.0)
    assert 300.0 < end < 700.0
    (passage,) = demo.section_times(50.0, end)
    assert passage == pytest.approx(15.0, abs=0.05)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("skill", "abc", "demonstrator.skill must be a number, got 'abc'"),
        ("reaction_ms", -5.0, "demonstrator.reaction_ms must be >= 0, got -5"),
        ("steer_noise", float("nan"), "demonstrator.steer_noise must be a number or null"),
        ("hold_min_ms", True, "demonstrator.hold_min_ms must be a number, got True"),
    ],
)
def test_bad_driver_parameters_are_one_line_config_errors(tmp_path, key, value, message):
    from macrolab import registry
    from macrolab.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        registry.build("demonstrator", {"name": "scripted", key: value})


def test_scripted_driver_refuses_a_simulator_without_a_track_before_driving(tmp_path, capsys):
    from macrolab.errors import MacrolabError

    with pytest.raises(MacrolabError, match="exposes its track"):
        collect_demonstrations(
            {"name": "highway_racetrack"},
            {"name": "scripted", "races": 1, "laps": 1},
            None,
            0,
            tmp_path,
            progress=True,
        )
    assert "scripted races" not in capsys.readouterr().err  # no progress bar was started
    assert not (tmp_path / "demo.csv.gz").exists()
