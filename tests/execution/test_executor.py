"""The generic Macro-Action Executor on a real (tiny) gymnasium env."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from macrolab import registry
from macrolab.errors import DataFileError
from macrolab.execution.executor import MacroExecutor, pack_for_simulator

from .corridor import Corridor, corridor_library


def make(goal=100.0, macros=None, **kwargs):
    env = Corridor(goal=goal)
    library = corridor_library(macros or [[(0.1, 60), (0.2, 40)], [(0.5, 20)]])
    packed = pack_for_simulator(library, env.movement_names)
    disc = registry.build(
        "discretiser",
        {"name": "grid", "features": {"position": {"low": 0, "high": 10, "bins": 10}}},
        feature_names=env.feature_names,
    )
    rew = registry.build(
        "reward", {"name": "section_time", "time_cost_per_s": 1.0, "progress_per_m": 0.1}
    )
    return env, MacroExecutor(env, packed, disc, rew, **kwargs)


def test_each_primitive_is_held_for_exactly_its_ticks():
    env, executor = make(max_episode_ticks=10)  # 2 decisions of macro 0 (5 ticks each)
    record = executor.run_episode(lambda s: 0, seed=0)
    assert env.actions[1:] == pytest.approx([0.1, 0.1, 0.1, 0.2, 0.2] * 2)
    assert [d.ticks for d in record.decisions] == [5, 5]
    assert record.truncated and not record.finished
    assert record.macro_usage.tolist() == [2, 0]


def test_a_macro_is_cut_when_the_episode_ends():
    # 0.1 x3 + 0.2 x2 = 0.7 per macro; the goal 1.0 is reached on the 2nd tick of the 2nd
    # primitive of the 2nd macro: 0.7 + 0.1 + 0.1 + 0.1 = 1.0 -> ticks 5 + 3 = 8.
    env, executor = make(goal=1.0 - 1e-9)
    record = executor.run_episode(lambda s: 0, seed=0)
    assert [d.ticks for d in record.decisions] == [5, 3]
    assert record.decisions[-1].terminal and record.finished
    assert record.ticks == 8 and len(env.actions) == 1 + 8
    assert record.section_time_s == pytest.approx(8 * 0.02)


def test_decision_records_state_reward_and_next_state():
    env, executor = make(goal=100.0, max_episode_ticks=15, gamma=0.5)
    choices = itertools.cycle([1, 0])
    record = executor.run_episode(lambda s: next(choices), seed=0)
    d0, d1, d2 = record.decisions[:3]
    assert (d0.state, d0.macro, d0.ticks) == (0, 1, 1)
    # reward per tick: -1 * 0.02 + 0.1 * push; inside a macro discounted by 0.5**i
    rewards = [-0.02 + 0.1 * p for p in (0.1, 0.1, 0.1, 0.2, 0.2)]
    assert d0.reward == pytest.approx(-0.02 + 0.05)
    assert d1.reward == pytest.approx(sum(0.5**i * r for i, r in enumerate(rewards)))
    assert d0.next_state == d1.state == 0  # position 0.5 is still in bin [0, 1)
    assert d1.next_state == d2.state == 1  # position 1.2
    # the episode return is the undiscounted sum of every tick's reward
    pushes = env.actions[1:]
    assert len(pushes) == 15 == record.ticks
    assert record.ret == pytest.approx(sum(-0.02 + 0.1 * p for p in pushes))


def test_path_is_recorded_per_tick():
    _, executor = make(max_episode_ticks=7)
    record = executor.run_episode(lambda s: 0, seed=0, record_path=True)
    assert len(record.path["x"]) == 7
    assert record.path["steer"].shape == (7,)  # no steer movement here: NaN column
    np.testing.assert_allclose(record.path["time_s"], 0.02 * np.arange(1, 8))


def test_library_movements_must_match_the_simulator():
    library = corridor_library([[(0.1, 20)]])
    with pytest.raises(DataFileError, match=r"lib.json: macro movements \['push'\] do not match"):
        pack_for_simulator(library, ("steer", "accel", "brake"), source="lib.json")
