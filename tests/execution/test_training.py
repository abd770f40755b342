"""Training on the generic path: callbacks, outputs, checkpoints, resume, Ctrl-C, bad input."""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from macrolab.errors import ConfigError, DataFileError
from macrolab.execution.checkpoint import load_checkpoint, save_checkpoint
from macrolab.execution.training import TrainingInterrupted, train

from .corridor import Corridor, corridor_library

MACROS = [[(0.5, 100)], [(-0.5, 100)], [(1.0, 60), (0.2, 40)], [(0.0, 200)]]
DISCRETISER = {"name": "grid", "features": {"position": {"low": 0, "high": 10, "bins": 10}}}
REWARD = {"name": "section_time", "off_track_penalty": 10.0}
LEARNER = {"name": "monte_carlo", "epsilon_start": 0.5, "epsilon_end": 0.05,
           "epsilon_decay_episodes": 40}  # fmt: skip


def run(tmp_path, name, *, episodes=60, checkpoint_every=20, resume=None, callbacks=(), **over):
    training = {"episodes": episodes, "eval_every": 20, "checkpoint_every": checkpoint_every,
                "max_episode_s": 2.0, "progress": False, "resume": resume,
                "keep_checkpoint": over.pop("keep_checkpoint", True)}  # fmt: skip
    if "guide_share" in over:
        training["guide_share"] = over.pop("guide_share")
    return train(
        simulator=over.pop("env", None) or Corridor(goal=10.0),
        discretiser=over.pop("discretiser", DISCRETISER),
        reward=over.pop("reward", REWARD),
        learner=over.pop("learner", LEARNER),
        training=training,
        library=corridor_library(MACROS),
        seed=over.pop("seed", 7),
        out_dir=tmp_path / name,
        callbacks=callbacks,
    )


def assert_same_result(a, b):
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    for name in a.curves.FIELDS:
        np.testing.assert_array_equal(getattr(a.curves, name), getattr(b.curves, name))
    assert a.final.summary() == b.final.summary()
    assert [e.summary() for e in a.evaluations] == [e.summary() for e in b.evaluations]


def test_training_learns_and_writes_results(tmp_path):
    seen = []
    result = run(tmp_path, "a", callbacks=[seen.append])
    assert [m.episode for m in seen] == list(range(60))
    assert set(seen[0].as_metrics()) >= {"train/return", "train/off_track"}
    assert result.path_used == "generic"
    # the greedy policy reaches the goal (10 m) well inside the 2 s limit
    assert result.final.completed and result.final.section_time_s < 1.0
    assert result.curves.finished[-10:].mean() > 0.5
    assert result.curves.macro_usage.sum() == result.curves.decisions.sum()
    document = json.loads((tmp_path / "a" / "evaluation.json").read_text())
    assert document["final"]["completed"] is True
    assert [e["episode"] for e in document["evaluations"]] == [20, 40, 60]
    with np.load(tmp_path / "a" / "q_table.npz") as data:
        np.testing.assert_array_equal(data["q"], result.q)
    assert (tmp_path / "a" / "curves.csv").read_text().count("\n") == 61
    assert (tmp_path / "a" / "checkpoint.npz").is_file()  # training.keep_checkpoint: true
    run(tmp_path, "b", episodes=20, keep_checkpoint=False)
    assert not (tmp_path / "b" / "checkpoint.npz").exists()  # a finished run needs none


def test_resume_equals_uninterrupted(tmp_path):
    whole = run(tmp_path, "whole")
    first = run(tmp_path, "first", episodes=30, checkpoint_every=10)
    checkpoint = tmp_path / "first" / "checkpoint.npz"
    assert load_checkpoint(checkpoint).episode == 30
    resumed = run(tmp_path, "resumed", resume=str(checkpoint))
    assert_same_result(whole, resumed)
    # the training's wall time is kept across the stop: the checkpoint carries the first run's
    assert whole.resumed_wall_s == first.resumed_wall_s == 0.0
    assert load_checkpoint(checkpoint).header["wall_s"] == first.wall_s > 0
    assert resumed.resumed_wall_s == first.wall_s
    assert 0 < load_checkpoint(checkpoint).header["cpu_s"] == resumed.resumed_cpu_s
    evaluation = json.loads((tmp_path / "resumed" / "evaluation.json").read_text())
    assert evaluation["training_wall_s"] == resumed.wall_s + first.wall_s


@pytest.mark.parametrize("key", ["wall_s", "cpu_s"])
@pytest.mark.parametrize("spent", [-1.0, "soon", True, float("nan")])
def test_a_checkpoint_with_a_bad_time_spent_is_refused_in_one_line(tmp_path, key, spent):
    run(tmp_path, "first", episodes=20)
    saved = load_checkpoint(tmp_path / "first" / "checkpoint.npz")
    bad = tmp_path / "bad.npz"
    save_checkpoint(bad, episode=saved.episode, fingerprint=saved.fingerprint,
                    rng_state=saved.rng_state, arrays=saved.arrays,
                    header={**saved.header, key: spent})  # fmt: skip
    with pytest.raises(DataFileError, match=rf"{key} is .*, expected the seconds trained so far"):
        run(tmp_path, "resumed", resume=str(bad))


def test_a_finished_run_continued_with_more_episodes_equals_the_longer_run(tmp_path):
    """Ending on an evaluation episode (40 of eval_every 20), then continued to 60: the
    periodic evaluation at 40 that the 60-episode run makes is there too."""
    whole = run(tmp_path, "whole")
    run(tmp_path, "short", episodes=40)
    continued = run(tmp_path, "continued", resume=str(tmp_path / "short" / "checkpoint.npz"))
    assert 40 in [e.episode for e in whole.evaluations]
    assert_same_result(whole, continued)


def test_ctrl_c_saves_a_checkpoint_and_resume_continues_exactly(tmp_path):
    whole = run(tmp_path, "whole")

    def interrupt(metrics):
        if metrics.episode == 24:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(TrainingInterrupted, match="training.resume=") as caught:
        run(tmp_path, "cut", callbacks=[interrupt])
    assert load_checkpoint(caught.value.checkpoint).episode == 25
    resumed = run(tmp_path, "resumed", resume=str(caught.value.checkpoint))
    assert_same_result(whole, resumed)


def test_a_checkpoint_from_another_config_is_refused(tmp_path):
    run(tmp_path, "first", episodes=20)
    checkpoint = str(tmp_path / "first" / "checkpoint.npz")
    other = {**REWARD, "off_track_penalty": 50.0}
    with pytest.raises(DataFileError, match=r"another configuration \(differs in: reward\)"):
        run(tmp_path, "second", resume=checkpoint, reward=other)
    with pytest.raises(DataFileError, match="differs in: seed"):
        run(tmp_path, "third", resume=checkpoint, seed=8)
    assert not (tmp_path / "second").exists()


def test_bad_input_is_one_line_before_work(tmp_path):
    bad = {"name": "grid", "features": {"lateral_m": [-1, 1]}}
    with pytest.raises(ConfigError, match="'lateral_m' is not an observation feature.*position"):
        run(tmp_path, "x", discretiser=bad)
    with pytest.raises(DataFileError, match="no such file"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"progress": False}, library=tmp_path / "missing.json", seed=0)  # fmt: skip
    with pytest.raises(DataFileError, match="no such checkpoint"):
        run(tmp_path, "y", resume=str(tmp_path / "nope.npz"))
    with pytest.raises(ConfigError, match="training.path"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"path": "fast"}, library=corridor_library(MACROS), seed=0)  # fmt: skip
    with pytest.raises(ConfigError, match=r"training.guide_share must be a number in \[0, 1\]"):
        run(tmp_path, "z", guide_share=1.5)
    with pytest.raises(ConfigError, match="guide_share needs the built-in track_driving"):
        run(tmp_path, "w", guide_share=0.1)  # the corridor cannot copy its states
    for share in (-0.1, 2, True, "half"):
        with pytest.raises(ConfigError, match=r"training.exploring_starts must be a number in"):
            train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
                  training={"progress": False, "exploring_starts": share},
                  library=corridor_library(MACROS), seed=0)  # fmt: skip
    with pytest.raises(ConfigError, match="exploring_starts needs a simulator that can start"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"progress": False, "exploring_starts": 0.2},
              library=corridor_library(MACROS), seed=0)  # fmt: skip


def test_compiled_path_is_refused_for_a_simulator_it_cannot_compile(tmp_path):
    with pytest.raises(ConfigError, match="training.path=compiled is not available"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"path": "compiled", "progress": False, "episodes": 2, "max_episode_s": 2.0},
              library=corridor_library(MACROS), seed=0)  # fmt: skip


def test_quantile_discretiser_fits_on_rollouts_and_q_learning_trains(tmp_path):
    quantile = {"name": "quantile", "features": {"position": 6, "velocity": [-0.1, 0.1]}}
    q = {"name": "q_learning", "alpha": 0.2, "gamma": 0.99}
    result = run(tmp_path, "q", discretiser=quantile, learner=q, episodes=40)
    edges = result.discretiser.edges[0]
    assert 1 <= len(edges) <= 5 and np.all(np.diff(edges) > 0)
    assert result.q.shape == (result.discretiser.n_states, len(MACROS))
    assert np.any(result.q != 0)
    # a resumed run uses the fitted edges from the checkpoint, not a new fit
    resumed = run(tmp_path, "q2", discretiser=quantile, learner=q, episodes=40,
                  resume=str(tmp_path / "q" / "checkpoint.npz"))  # fmt: skip
    np.testing.assert_array_equal(resumed.discretiser.edges[0], edges)


def test_resume_over_tilings_and_one_state_exploration_equals_uninterrupted(tmp_path):
    over = {
        "discretiser": {**DISCRETISER, "tilings": 3},
        "learner": {**LEARNER, "exploration": "one_state_per_episode"},
    }
    whole = run(tmp_path, "whole", **dict(over))
    assert whole.q.shape[0] == 3 * whole.discretiser.n_tile_states  # one table per tiling
    run(tmp_path, "first", episodes=30, checkpoint_every=10, **dict(over))
    resumed = run(tmp_path, "resumed", resume=str(tmp_path / "first" / "checkpoint.npz"), **over)
    assert_same_result(whole, resumed)
    with pytest.raises(DataFileError, match="differs in: discretiser"):
        run(tmp_path, "other", resume=str(tmp_path / "first" / "checkpoint.npz"),
            learner=over["learner"])  # fmt: skip


def test_a_broken_plugin_stops_in_one_line_before_training(tmp_path, scratch_registry):
    """A plugin's conformance check runs before training: its failure names the component."""
    from macrolab.errors import MacrolabError

    registry = scratch_registry

    @registry.register("reward", "_test_array_reward")
    class ArrayReward:
        def reset(self, observation, info) -> None:
            return None

        def __call__(self, observation, action, info, terminated, truncated):
            return np.zeros(2)

    @registry.register("reward", "_test_two_argument_reward")
    class TwoArgumentReward(ArrayReward):
        def __call__(self, observation, info):
            return 0.0

    @registry.register("discretiser", "_test_out_of_range")
    class OutOfRange:
        def __init__(self, feature_names) -> None:
            self.n_states = 4

        def __call__(self, observation) -> int:
            return 99

    @registry.register("learner", "_test_fixed_shape")
    def fixed_shape(n_states: int, n_macros: int):
        from macrolab.execution.learners import MonteCarlo

        return MonteCarlo(n_states=3, n_macros=n_macros)  # ignores n_states

    cases = [
        ({"reward": {"name": "_test_array_reward"}},
         "reward '_test_array_reward' (a plugin) fails its protocol check: ProtocolViolation: "
         "reward must be a finite float, got array"),
        ({"reward": {"name": "_test_two_argument_reward"}},
         "reward '_test_two_argument_reward' (a plugin) fails its protocol check: TypeError: "),
        ({"discretiser": {"name": "_test_out_of_range"}},
         "discretiser '_test_out_of_range' (a plugin) fails its protocol check: "
         "ProtocolViolation: states outside range(4): [99]"),
        ({"learner": {"name": "_test_fixed_shape"}},
         "learner '_test_fixed_shape' (a plugin) fails its protocol check: ProtocolViolation: "
         "q has shape (3, 3)"),
    ]  # fmt: skip
    for parts, message in cases:
        with pytest.raises(MacrolabError) as raised:
            run(tmp_path, "broken", **parts)
        assert str(raised.value).startswith(message) and "\n" not in str(raised.value)
        assert not list((tmp_path / "broken").glob("*"))  # nothing written


def test_callbacks_see_every_hook_in_order(tmp_path):
    from macrolab.execution.callbacks import TrainingCallback

    class Recorder(TrainingCallback):
        def __init__(self):
            self.calls = []

        def on_training_start(self, state):
            self.calls.append(("start", state.episode, state.runner))

        def on_episode_end(self, metrics):
            self.calls.append(("episode", metrics.episode))

        def on_evaluation(self, evaluation):
            self.calls.append(("evaluation", evaluation.episode))

        def on_training_end(self, state):
            self.calls.append(("end", state.episode, sorted(state.files)))

        def close(self):
            self.calls.append(("close",))

    recorder = Recorder()
    run(tmp_path, "a", episodes=40, callbacks=[recorder])
    calls = recorder.calls
    assert calls[0] == ("start", 0, "generic")
    assert [c[1] for c in calls if c[0] == "episode"] == list(range(40))
    assert [c[1] for c in calls if c[0] == "evaluation"] == [20, 40]
    assert calls.index(("evaluation", 20)) == calls.index(("episode", 19)) + 1
    assert calls[-2][:2] == ("end", 40) and "checkpoint" in calls[-2][2]  # keep_checkpoint
    assert calls[-1] == ("close",)


def test_callbacks_config_chooses_them_and_none_changes_what_is_learnt(tmp_path):
    whole = run(tmp_path, "whole", episodes=40)
    bare = train(simulator=Corridor(goal=10.0), discretiser=DISCRETISER, reward=REWARD,
                 learner=LEARNER, training={"episodes": 40, "eval_every": 20, "progress": False,
                                            "max_episode_s": 2.0},
                 library=corridor_library(MACROS), seed=7, out_dir=tmp_path / "bare",
                 callbacks_config={"progress": None})  # fmt: skip
    np.testing.assert_array_equal(whole.q, bare.q)
    assert [e.episode for e in bare.evaluations] == [40]  # only the loop's final evaluation
    assert not (tmp_path / "bare" / "checkpoint.npz").exists()
    assert "checkpoint" not in bare.files


def test_a_registered_callback_is_chosen_by_config(tmp_path, scratch_registry):
    from macrolab.execution.callbacks import TrainingCallback

    seen = []

    @scratch_registry.register("callback", "_test_every")
    class Every(TrainingCallback):
        """Records every ``every``-th episode."""

        def __init__(self, every: int = 5):
            self.every = every

        def on_episode_end(self, metrics):
            if metrics.episode % self.every == 0:
                seen.append(metrics.episode)

    train(simulator=Corridor(goal=10.0), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
          training={"episodes": 30, "progress": False, "max_episode_s": 2.0},
          library=corridor_library(MACROS), seed=7,
          callbacks_config={"mine": {"name": "_test_every", "every": 10}})  # fmt: skip
    assert seen == [0, 10, 20]
    with pytest.raises(ConfigError, match="callback._test_every.*evry"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"episodes": 2, "progress": False, "max_episode_s": 2.0},
              library=corridor_library(MACROS),
              seed=0, callbacks_config={"mine": {"name": "_test_every", "evry": 10}})  # fmt: skip
    with pytest.raises(ConfigError, match="callbacks.progress must be a mapping"):
        train(simulator=Corridor(), discretiser=DISCRETISER, reward=REWARD, learner=LEARNER,
              training={"episodes": 2, "progress": False, "max_episode_s": 2.0},
              library=corridor_library(MACROS),
              seed=0, callbacks_config={"progress": "yes"})  # fmt: skip


@pytest.mark.parametrize("tilings", [1, 4])
def test_the_compiled_greedy_evaluation_equals_the_generic_one(tilings):
    """Issue 21: evaluations run in numba when training does; the same draws, ticks and path."""
    from macrolab.execution.evaluation import evaluate
    from macrolab.execution.setup import prepare

    from .test_paths_agree import DISCRETISER as GRID
    from .test_paths_agree import REWARD as DRIVING_REWARD
    from .test_paths_agree import SIMULATOR, driving_library

    setup = prepare(simulator=SIMULATOR, discretiser={**GRID, "tilings": tilings},
                    reward=DRIVING_REWARD, learner={"name": "monte_carlo"},
                    training={"episodes": 10, "progress": False, "max_episode_s": 30.0},
                    library=driving_library(), seed=3)  # fmt: skip
    rng = np.random.default_rng(0)
    shape = setup.learner.q.shape
    tables = [np.zeros(shape), rng.normal(size=shape), rng.integers(0, 2, size=shape) * 1.0]
    for q in tables:  # ties everywhere, none, many
        setup.learner.q[...] = q
        for episodes in (0, 7):
            generic = evaluate(setup, episodes)
            compiled = evaluate(setup, episodes, path="compiled")
            assert compiled.summary() == generic.summary()
            assert sorted(compiled.path) == sorted(generic.path)
            for column, values in generic.path.items():
                np.testing.assert_array_equal(compiled.path[column], values, err_msg=column)
