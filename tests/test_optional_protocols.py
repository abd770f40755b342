"""The optional protocols that replaced getattr probes (issue 18): a component with the member is
read through it, one without gets the documented default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from macrolab import protocols
from macrolab.demonstrations.collect import CountingDemonstrator, _Recording
from macrolab.demonstrations.recording import RaceLog, track_length_of
from macrolab.demonstrations.segmentation import segment_races
from macrolab.experiment.policy_model import GreedyMacroPolicy
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.distances import Diff, Spans
from macrolab.generation.selectors import maximin_select, medoid_loss
from macrolab.simulators import base
from macrolab.simulators.track_driving.env import TrackDrivingEnv
from macrolab.units import TICK_MS
from macrolab.wrappers import build_reward


class BareEnv(gym.Env):
    """A gymnasium env with none of a simulator's optional members."""

    action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)


class OnlyOneToAll:
    """A distance satisfying the Distance protocol without the base class's hooks."""

    def __init__(self) -> None:
        self.diff = Diff()

    def one_to_all(self, spans: Spans, i: int) -> np.ndarray:
        return self.diff.one_to_all(spans, i)


class OneCellDiscretiser:
    """A discretiser with no tile coding, features or kind."""

    n_states = 3

    def __call__(self, observation: np.ndarray) -> int:
        return 0


def test_a_bare_simulator_gets_the_defaults():
    env = BareEnv()
    assert base.tick_ms_of(env) == TICK_MS
    assert base.track_of(env) is None
    assert track_length_of(env) is None
    for optional in (base.TrackedSimulator, base.LappingSimulator, base.CarSimulator,
                     base.ExploringStartSimulator):  # fmt: skip
        assert not isinstance(env.unwrapped, optional)


def test_a_driving_simulator_has_every_optional_member():
    env = TrackDrivingEnv(laps=2)
    unwrapped = env.unwrapped
    assert base.tick_ms_of(env) == unwrapped.tick_ms
    assert base.track_of(env) is unwrapped.track
    assert track_length_of(env) == unwrapped.track.length_m
    assert isinstance(unwrapped, base.LappingSimulator) and unwrapped.laps == 2
    assert isinstance(unwrapped, base.CarSimulator)
    assert isinstance(unwrapped, protocols.TrackSimulator)
    assert isinstance(unwrapped, protocols.ExploringStartSimulator)


def test_protocols_re_exports_the_simulators_optional_members():
    """One definition: macrolab.protocols names the simulators layer's classes."""
    for name in protocols.SIMULATOR_MEMBERS:
        assert getattr(protocols, name) is vars(base)[name]
    assert base.TrackedSimulator in protocols.TrackSimulator.__mro__  # builds on it


def test_attempt_counts_only_from_a_counting_demonstrator(tmp_path):
    def recording(demonstrator: object) -> _Recording:
        return _Recording({}, {}, 0, "key", tmp_path / "demo.csv.gz", demonstrator)

    assert recording(object()).attempts_so_far() == {}

    class Counting:
        def attempt_counts(self) -> dict[str, int]:
            return {"attempts": 3}

    assert isinstance(Counting(), CountingDemonstrator)
    counted = recording(Counting())
    counted.earlier_attempts = {"attempts": 2}
    assert counted.attempts_so_far() == {"attempts": 5}


def test_a_plain_array_segments_like_a_race_log_of_the_default_tick():
    rng = np.random.default_rng(0)
    movements = np.repeat(rng.uniform(0, 1, (6, 3)).astype(np.float32), 10, axis=0)
    movements[:, 0] = movements[:, 0] * 2 - 1
    log = RaceLog(t_ms=np.arange(len(movements)) * TICK_MS, movements=movements)
    assert log.dt_ms == TICK_MS
    from_array, from_log = segment_races([movements]), segment_races([log])
    assert np.array_equal(from_array.duration_ms, from_log.duration_ms)
    assert np.array_equal(from_array.movements, from_log.movements)


def test_a_distance_without_hooks_selects_as_diff_does():
    from macrolab.generation.synthetic import synthetic_driving_primitives

    primitives = synthetic_driving_primitives(n_races=1, seed=1)
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 400))
    plain = OnlyOneToAll()
    assert not isinstance(plain, protocols.NearestUpdatingDistance | protocols.MaximinStepDistance)
    chosen = maximin_select(spans, plain, 12)  # type: ignore[arg-type]
    assert chosen.tolist() == maximin_select(spans, Diff(), 12).tolist()
    assert medoid_loss(spans, plain, chosen) == medoid_loss(spans, Diff(), chosen)  # type: ignore[arg-type]


def test_a_discretiser_without_tile_coding_is_one_table():
    policy = GreedyMacroPolicy(OneCellDiscretiser(), ("x",))
    assert (policy.tilings, policy.n_tile_states) == (1, 0)
    assert not isinstance(OneCellDiscretiser(), protocols.FeatureDiscretiser)
    assert not isinstance(OneCellDiscretiser(), protocols.KindDiscretiser)


def test_a_reward_object_is_used_as_it_is():
    class Constant:
        def reset(self, observation: np.ndarray, info: dict) -> None:
            pass

        def __call__(self, *args: object) -> float:
            return 1.0

    reward = Constant()
    assert build_reward(reward, BareEnv()) is reward


def test_the_grid_discretiser_has_features_kind_and_tile_coding():
    from macrolab.execution.discretisers import GridDiscretiser

    grid = GridDiscretiser(features={"speed_mps": [10.0, 20.0]}, feature_names=("speed_mps", "x"))
    assert isinstance(grid, protocols.FeatureDiscretiser) and grid.features == ("speed_mps",)
    assert isinstance(grid, protocols.KindDiscretiser) and grid.kind == "grid"
    policy = GreedyMacroPolicy(grid, ("speed_mps", "x"))
    assert (policy.tilings, policy.n_tile_states) == (grid.tilings, grid.n_tile_states)
