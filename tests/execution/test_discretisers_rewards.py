"""Discretisers (grid, quantile) and the Reward Collector."""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.execution.rewards import SectionTimeReward

NAMES = ("progress_m", "lateral_m", "heading_error_rad", "speed_mps")


def grid(features, **context):
    return registry.build(
        "discretiser", {"name": "grid", "features": features}, feature_names=NAMES, **context
    )


def test_grid_bins_by_name_row_major():
    d = grid({"lateral_m": [-1.0, 1.0], "speed_mps": {"low": 0, "high": 30, "bins": 3}})
    assert d.n_states == 9
    obs = np.array([0.0, 0.5, 0.0, 25.0])  # lateral bin 1 of 3, speed bin 2 of 3
    assert d(obs) == 1 * 3 + 2
    assert d.bin_of(5) == {"lateral_m": 1, "speed_mps": 2}
    assert d.describe(5) == {"lateral_m": (-1.0, 1.0), "speed_mps": (20.0, np.inf)}
    # a value exactly on an edge belongs to the bin above it; beyond the ends to the end bins
    assert d(np.array([0, 1.0, 0, -5.0])) == 2 * 3 + 0


def test_grid_section_relative_progress_bins():
    d = grid({"progress_m": {"low": 0, "high": "section", "bins": 4}}, section_length_m=400.0)
    np.testing.assert_allclose(d.edges[0], [100, 200, 300])
    with pytest.raises(ConfigError, match="'section' needs a simulator"):
        grid({"progress_m": {"low": 0, "high": "section", "bins": 4}})


def test_grid_refuses_unknown_feature_and_bad_edges():
    with pytest.raises(ConfigError, match="'curvature' is not an observation feature.*progress_m"):
        grid({"curvature": [0.0]})
    with pytest.raises(ConfigError, match="strictly increasing"):
        grid({"lateral_m": [1.0, -1.0]})
    with pytest.raises(ConfigError, match="low, high, bins"):
        grid({"lateral_m": {"low": 0, "bins": 2}})


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-50, 50, allow_nan=False), min_size=4, max_size=4))
def test_grid_state_is_in_range_and_matches_searchsorted(values):
    d = grid({"lateral_m": [-3, -1, 1, 3], "speed_mps": {"low": 0, "high": 40, "bins": 8}})
    obs = np.array(values)
    state = d(obs)
    assert 0 <= state < d.n_states
    expected = np.searchsorted(d.edges[0], obs[1], side="right") * 8 + np.searchsorted(
        d.edges[1], obs[3], side="right"
    )
    assert state == expected


def test_quantile_bins_are_equal_frequency():
    d = registry.build(
        "discretiser",
        {"name": "quantile", "features": {"speed_mps": 4, "lateral_m": [0.0]}},
        feature_names=NAMES,
    )
    assert d.needs_fit
    rng = np.random.default_rng(0)
    speeds = rng.uniform(0, 40, 4000)
    d.fit({"speed_mps": speeds})
    assert not d.needs_fit and d.n_states == 4 * 2
    counts = np.bincount([d(np.array([0, 0.5, 0, s])) for s in speeds], minlength=d.n_states)[1::2]
    assert counts.min() > 900 and counts.max() < 1100


def test_section_time_reward_ranks_finished_runs_by_time():
    reward = SectionTimeReward(
        time_cost_per_s=1.0, progress_per_m=0.1, off_track_penalty=100.0, finish_bonus=0.0
    )

    def episode_return(speed, ticks, finish=True, off=False):
        reward.reset(None, {"progress_m": 0.0})
        total = 0.0
        for t in range(1, ticks + 1):
            last = t == ticks
            info = {"progress_m": speed * 0.02 * t, "finished": finish and last,
                    "off_track": off and last}  # fmt: skip
            total += reward(None, None, info, last, False)
        return total

    # the same 100 m in 5 s vs 4 s: the faster run scores 1 s x time cost higher
    assert episode_return(20, 250) == pytest.approx(10 - 5)
    assert episode_return(25, 200) == pytest.approx(10 - 4)
    # leaving the track even at the very end is worse than any finish within the time limit
    assert episode_return(20, 249, finish=False, off=True) < episode_return(1.67, 3000)
    np.testing.assert_allclose(reward.compiled_parameters(), [0.02, 0.1, 100.0, 0.0, 0.0, 0.0])


def test_unfinished_term_charges_the_distance_left_on_the_last_tick():
    reward = registry.build(
        "reward",
        {"name": "time_only", "off_track_penalty": 10.0, "unfinished_per_m": 0.5},
        section_length_m=100.0,
    )
    reward.reset(None, {"progress_m": 0.0})
    running = reward(None, None, {"progress_m": 30.0}, False, False)
    assert running == pytest.approx(-0.02)
    crash = reward(None, None, {"progress_m": 40.0, "off_track": True}, True, False)
    assert crash == pytest.approx(-0.02 - 10.0 - 0.5 * 60.0)
    with pytest.raises(ConfigError, match="unfinished_per_m needs a simulator"):
        registry.build("reward", {"name": "time_only", "unfinished_per_m": 0.5})


def test_timeout_penalty_charges_running_out_of_time_only():
    reward = registry.build("reward", {"name": "progress", "progress_per_m": 1.0,
                                       "off_track_penalty": 25.0, "timeout_penalty": 25.0})  # fmt: skip
    reward.reset(None, {"progress_m": 0.0})
    assert reward(None, None, {"progress_m": 10.0}, False, False) == pytest.approx(10.0)
    # out of time: the metres of the tick, minus the penalty
    assert reward(None, None, {"progress_m": 12.0}, False, True) == pytest.approx(2.0 - 25.0)
    reward.reset(None, {"progress_m": 0.0})
    # leaving the track pays the off-track penalty once, not the timeout's too
    assert reward(None, None, {"progress_m": 5.0, "off_track": True}, True, False) == (
        pytest.approx(5.0 - 25.0)
    )
    reward.reset(None, {"progress_m": 0.0})
    assert reward(None, None, {"progress_m": 5.0, "finished": True}, True, False) == 5.0
    np.testing.assert_allclose(reward.compiled_parameters(), [0.0, 1.0, 25.0, 0.0, 0.0, 25.0])


@pytest.mark.parametrize(
    "name, parameters",
    [
        # time cost per 20 ms tick, progress per m, off-track penalty, finish bonus, unfinished/m,
        # timeout penalty
        ("section_time", [0.02, 0.1, 150.0, 0.0, 0.0, 0.0]),
        ("progress", [0.0, 0.1, 100.0, 0.0, 0.0, 0.0]),
        ("time_only", [0.02, 0.0, 100.0, 0.0, 0.0, 0.0]),
    ],
)
def test_reward_configs_build_with_their_documented_defaults(name, parameters):
    shipped = registry.load_config_file(str(files("macrolab.conf") / "reward" / f"{name}.yaml"))
    for config in ({"name": name}, shipped):  # the class defaults and the shipped config agree
        reward = registry.build("reward", config)
        np.testing.assert_allclose(reward.compiled_parameters(), parameters)


def test_reward_configs_refuse_a_negative_penalty():
    with pytest.raises(ConfigError, match="off_track_penalty must be >= 0"):
        registry.build("reward", {"name": "section_time", "off_track_penalty": -1})


def test_quantile_bins_fitted_on_a_demonstration_file(tmp_path):
    from macrolab.demonstrations.demofile import DemoSet, save_demo
    from macrolab.demonstrations.recording import RaceLog
    from macrolab.execution.training import train

    from .test_paths_agree import SIMULATOR, driving_library

    n = 400
    rng = np.random.default_rng(3)
    states = {"x": np.zeros(n), "y": np.zeros(n), "progress_m": np.linspace(0, 100, n),
              "distance_m": np.linspace(0, 100, n), "lateral_m": rng.normal(0, 3, n),
              "speed_mps": rng.uniform(5, 35, n)}  # fmt: skip
    race = RaceLog(t_ms=np.arange(n) * 20, movements=np.zeros((n, 3), np.float32),
                   states=states, lap=np.zeros(n, np.int32))  # fmt: skip
    demo = save_demo(DemoSet([race], {"dt_ms": 20}), tmp_path / "demo.csv.gz")
    features = {"progress_frac": {"low": 0, "high": 1, "bins": 4}, "lateral_m": 3, "speed_mps": 4}
    result = train(
        simulator=SIMULATOR,
        discretiser={"name": "quantile", "features": features, "demonstrations": str(demo)},
        reward={"name": "section_time"},
        learner={"name": "monte_carlo"},
        training={"episodes": 2, "progress": False, "max_episode_s": 30.0},
        library=driving_library(),
        seed=0,
    )
    edges = result.discretiser.edges
    np.testing.assert_allclose(
        edges[1], np.quantile(states["lateral_m"], [1 / 3, 2 / 3]), rtol=1e-6
    )
    np.testing.assert_allclose(
        edges[2], np.quantile(states["speed_mps"], [0.25, 0.5, 0.75]), rtol=1e-6
    )
    assert result.q.shape[0] == 4 * 3 * 4 and result.path_used == "compiled"
    missing = {
        "name": "quantile",
        "features": {"heading_error_rad": 3},
        "demonstrations": str(demo),
    }
    with pytest.raises(ConfigError, match="has no per-tick 'heading_error_rad'"):
        train(simulator=SIMULATOR, discretiser=missing, reward={"name": "section_time"},
              learner={"name": "monte_carlo"}, training={"episodes": 1, "progress": False},
              library=driving_library(), seed=0)  # fmt: skip


def test_tilings_are_offset_copies_of_the_grid_coded_into_one_state():
    features = {"lateral_m": [-2.0, 0.0, 2.0], "speed_mps": [10.0, 20.0]}
    plain = grid(features)
    tiled = registry.build(
        "discretiser",
        {"name": "grid", "features": features, "tilings": 2},
        feature_names=NAMES,
    )
    assert tiled.n_tile_states == plain.n_states == 12 and tiled.n_states == 12**2
    # tiling t is shifted by (t / 2 - 1/2) of the mean bin width: -1 m / -5 m/s, then 0
    np.testing.assert_array_equal(tiled.tile_edges[0][0], [-3.0, -1.0, 1.0])
    np.testing.assert_array_equal(tiled.tile_edges[1][1], [10.0, 20.0])
    obs = np.array([0.0, -1.5, 0.0, 12.0])
    first = grid({"lateral_m": [-3.0, -1.0, 1.0], "speed_mps": [5.0, 15.0]})(obs)
    second = plain(obs)
    assert tiled.cells(tiled(obs)) == [first, second]
    assert tiled(obs) == first + 12 * second


@settings(max_examples=60, deadline=None)
@given(
    lateral=st.floats(-10, 10),
    speed=st.floats(0, 50),
    tilings=st.integers(1, 5),
)
def test_tiled_state_codes_decode_to_each_tilings_cell(lateral, speed, tilings):
    tiled = registry.build(
        "discretiser",
        {"name": "grid", "features": {"lateral_m": [-4.0, 0.0, 4.0], "speed_mps": [15.0, 30.0]},
         "tilings": tilings},
        feature_names=NAMES,
    )  # fmt: skip
    obs = np.array([0.0, lateral, 0.0, speed])
    code = tiled(obs)
    assert 0 <= code < tiled.n_states
    for t, cell in enumerate(tiled.cells(code)):
        edges = tiled.tile_edges[t]
        expected = np.searchsorted(edges[0], lateral, side="right") * 3 + np.searchsorted(
            edges[1], speed, side="right"
        )
        assert cell == expected


def test_tilings_are_checked():
    with pytest.raises(ConfigError, match="tilings must be an int >= 1"):
        registry.build(
            "discretiser",
            {"name": "grid", "features": {"lateral_m": [0.0]}, "tilings": 0},
            feature_names=NAMES,
        )
    with pytest.raises(ConfigError, match="more state codes than an int64"):
        registry.build(
            "discretiser",
            {"name": "grid", "features": {"speed_mps": {"low": 0, "high": 1, "bins": 1000}},
             "tilings": 7},
            feature_names=NAMES,
        )  # fmt: skip


def test_shipped_quantile_config_fits_on_a_recorded_demonstration(tmp_path):
    """``discretiser=quantile discretiser.demonstrations=demo.csv.gz`` as docs/execution.md
    shows it: every feature the shipped config fits is one a demonstration file records."""
    from macrolab.demonstrations.collect import collect_demonstrations
    from macrolab.execution.training import train

    from .test_paths_agree import SIMULATOR, driving_library

    collected = collect_demonstrations(
        {"name": "track_driving"}, {"name": "scripted", "races": 1, "laps": 1}, {},
        seed=0, out_dir=tmp_path / "demo", progress=False,
    )  # fmt: skip
    shipped = registry.load_config_file(
        str(files("macrolab.conf") / "discretiser" / "quantile.yaml")
    )
    shipped["demonstrations"] = str(collected.demo_path)
    result = train(
        simulator=SIMULATOR, discretiser=shipped, reward={"name": "section_time"},
        learner={"name": "monte_carlo"}, library=driving_library(), seed=0,
        training={"episodes": 2, "progress": False, "max_episode_s": 30.0},
    )  # fmt: skip
    speeds = np.concatenate([race.states["speed_mps"] for race in collected.demo.races])
    quantiles = np.quantile(speeds, [0.2, 0.4, 0.6, 0.8])
    np.testing.assert_allclose(result.discretiser.edges[3], quantiles, rtol=1e-6)
