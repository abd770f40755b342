"""Demonstrations to Minari and back: a real scripted race, a real Minari dataset on disk."""

from __future__ import annotations

import socket

import numpy as np
import pytest

pytest.importorskip("minari")


@pytest.fixture
def no_network(monkeypatch):
    """Any connection attempt fails the test: export and import must work offline."""

    def refuse(*args, **kwargs):
        raise AssertionError(f"network call during a Minari round trip: {args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


def assert_same_demo(a, b):
    assert a.metadata == b.metadata
    assert len(a.races) == len(b.races)
    for x, y in zip(a.races, b.races, strict=True):
        np.testing.assert_array_equal(x.t_ms, y.t_ms)
        np.testing.assert_array_equal(x.movements, y.movements)
        assert x.movements.dtype == y.movements.dtype == np.float32
        assert sorted(x.states) == sorted(y.states)
        for name in x.states:
            np.testing.assert_array_equal(x.states[name], y.states[name], err_msg=name)
        if x.lap is None:
            assert y.lap is None
        else:
            np.testing.assert_array_equal(x.lap, y.lap)
        assert (x.start, x.lap_times_s, x.finished, x.off_track) == (
            y.start, y.lap_times_s, y.finished, y.off_track
        )  # fmt: skip
        assert (x.movement_names, x.dt_ms) == (y.movement_names, y.dt_ms)


def test_a_demonstration_goes_to_minari_and_back_unchanged(one_lap_demo, tmp_path, no_network):
    import minari

    from macrolab.demonstrations.demofile import load_demo
    from macrolab.demonstrations.minari_io import from_minari, to_minari

    demo = one_lap_demo.demo
    data = to_minari(demo, tmp_path, "macrolab/e_track_5/scripted-v0")
    assert data == tmp_path / "macrolab/e_track_5/scripted-v0/data"
    back = from_minari(tmp_path, "macrolab/e_track_5/scripted-v0")
    assert_same_demo(demo, back)
    # and through the demo file: the project's own format keeps reading what came back
    assert_same_demo(demo, load_demo(back.save(tmp_path / "back.csv.gz")))

    # Minari itself reads it as any offline-RL user would, from its local store only
    dataset = minari.MinariDataset(data)
    assert dataset.total_episodes == len(demo.races)
    episode = next(dataset.iterate_episodes())
    race = demo.races[0]
    assert episode.actions.shape == (len(race), 3)
    assert episode.observations.shape == (len(race) + 1, len(race.states))
    assert episode.terminations[-1] == (race.finished or race.off_track)
    assert episode.rewards.sum() == pytest.approx(
        race.states["distance_m"][-1] - race.start["distance_m"]
    )
    assert dataset.action_space.contains(episode.actions[0])


def test_minari_load_dataset_finds_it_by_id_offline(
    one_lap_demo, tmp_path, monkeypatch, no_network
):
    import minari

    from macrolab.demonstrations.minari_io import to_minari

    to_minari(one_lap_demo.demo, tmp_path, "macrolab/e_track_5/scripted-v0")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset("macrolab/e_track_5/scripted-v0")
    assert dataset.total_steps == len(one_lap_demo.demo.races[0])


def test_the_command_line_round_trip_and_its_one_line_errors(one_lap_demo, tmp_path, capsys):
    from macrolab.demonstrations.demofile import load_demo
    from macrolab.demonstrations.minari_io import main

    main(["export", str(one_lap_demo.demo_path), str(tmp_path), "--id", "m/t/d-v0"])
    main(["import", str(tmp_path), "m/t/d-v0", str(tmp_path / "back.csv.gz")])
    assert_same_demo(one_lap_demo.demo, load_demo(tmp_path / "back.csv.gz"))
    capsys.readouterr()
    with pytest.raises(SystemExit) as ended:  # the same id again: refused, nothing replaced
        main(["export", str(one_lap_demo.demo_path), str(tmp_path), "--id", "m/t/d-v0"])
    assert ended.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "already there" in err[0], err
    with pytest.raises(SystemExit) as ended:
        main(["import", str(tmp_path), "nothing/here-v0", str(tmp_path / "x.csv.gz")])
    assert ended.value.code == 2
    assert "no Minari dataset here" in capsys.readouterr().err
    assert not (tmp_path / "x.csv.gz").exists()
