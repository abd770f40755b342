"""The compiled path and the generic path: one meaning, the same result for the same seed.

Both draw exploration and tie-breaking from the same ``numpy.random.Generator`` in the same
order, step the same compiled car and compute the same per-tick reward in the same order, so on
the noise-free built-in simulator they must agree exactly: Q-table, visit counts, every curve
and every greedy evaluation.
"""

from __future__ import annotations

import numpy as np
import pytest

from macrolab.errors import ConfigError
from macrolab.generation.library import Macro, MacroLibrary

SIMULATOR = {"name": "track_driving", "start_m": 0.0, "end_m": 180.0, "max_time_s": 30.0}
DISCRETISER = {
    "name": "grid",
    "features": {
        "progress_frac": {"low": 0.0, "high": 1.0, "bins": 6},
        "lateral_m": [-3.0, 3.0],
        "speed_mps": [10.0, 20.0],
    },
}
REWARD = {"name": "section_time", "progress_per_m": 1.0, "off_track_penalty": 150.0}


def driving_library() -> MacroLibrary:
    """Six plain macros: full throttle straight, gentle left/right, brake, coast, a mix."""
    rows = [
        [([0.0, 1.0, 0.0], 600)],
        [([0.08, 0.8, 0.0], 400), ([0.04, 0.8, 0.0], 300)],
        [([-0.08, 0.8, 0.0], 400)],
        [([0.0, 0.0, 0.8], 300)],
        [([0.03, 0.0, 0.0], 500)],
        [([0.15, 0.5, 0.0], 200), ([0.0, 1.0, 0.0], 400), ([-0.05, 0.0, 0.3], 200)],
    ]
    macros = [
        Macro(np.array([m for m, _ in macro], np.float32), np.array([d for _, d in macro]))
        for macro in rows
    ]
    return MacroLibrary(("steer", "accel", "brake"), macros)


def both_paths(
    tmp_path,
    learner,
    episodes=24,
    discretiser=DISCRETISER,
    simulator=SIMULATOR,
    reward=REWARD,
    training=None,
):
    from macrolab.execution.training import train

    results = {}
    for path in ("generic", "compiled"):
        results[path] = train(
            simulator=simulator,
            discretiser=discretiser,
            reward=reward,
            learner=learner,
            training={
                "episodes": episodes,
                "eval_every": 12,
                "checkpoint_every": 12,
                "max_episode_s": 30.0,
                "path": path,
                "progress": False,
                "block_episodes": 5,
                **(training or {}),
            },  # fmt: skip
            library=driving_library(),
            seed=11,
            out_dir=tmp_path / path,
        )
    return results["generic"], results["compiled"]


def assert_same_training(generic, compiled):
    """Q-table, visits, every curve and every evaluation identical to the bit."""
    np.testing.assert_array_equal(generic.q, compiled.q)
    np.testing.assert_array_equal(generic.visits, compiled.visits)
    for name in generic.curves.FIELDS:
        np.testing.assert_array_equal(
            getattr(generic.curves, name), getattr(compiled.curves, name), err_msg=name
        )
    assert [e.summary() for e in generic.evaluations] == [e.summary() for e in compiled.evaluations]


@pytest.mark.parametrize(
    "learner",
    [
        {
            "name": "monte_carlo",
            "epsilon_start": 0.5,
            "epsilon_end": 0.1,
            "epsilon_decay_episodes": 20,
        },
        {"name": "monte_carlo", "first_visit": True, "gamma": 0.999, "epsilon_start": 0.3},
        {"name": "q_learning", "alpha": 0.3, "gamma": 0.998, "epsilon_start": 0.3},
        {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.1, "ucb_c": 2.5},
        {"name": "q_learning", "alpha": 0.3, "epsilon_start": 0.0, "ucb_c": 0.7},
        {"name": "monte_carlo", "exploration": "one_state_per_episode", "epsilon_start": 0.6},
        {"name": "q_learning", "exploration": "one_state_per_episode", "epsilon_start": 0.5},
    ],
    ids=[
        "mc-every-visit",
        "mc-first-visit",
        "smdp-q",
        "mc-ucb",
        "smdp-q-ucb",
        "mc-one-state",
        "smdp-q-one-state",
    ],  # fmt: skip
)
def test_compiled_and_generic_paths_agree_exactly(tmp_path, learner):
    generic, compiled = both_paths(tmp_path, learner)
    assert (generic.path_used, compiled.path_used) == ("generic", "compiled")
    assert generic.curves.ticks.sum() > 1000  # real driving happened
    assert generic.curves.decisions.min() >= 1
    assert_same_training(generic, compiled)


@pytest.mark.parametrize(
    "learner",
    [
        {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.4},
        {"name": "monte_carlo", "step_size": 0.2, "exploration": "one_state_per_episode",
         "epsilon_start": 0.6},
        {"name": "q_learning", "alpha": 0.3, "gamma": 0.998, "epsilon_start": 0.3},
    ],
    ids=["mc", "mc-constant-step-one-state", "smdp-q"],
)  # fmt: skip
def test_paths_agree_over_several_tilings(tmp_path, learner):
    generic, compiled = both_paths(tmp_path, learner, discretiser={**DISCRETISER, "tilings": 3})
    assert (generic.path_used, compiled.path_used) == ("generic", "compiled")
    assert generic.q.shape[0] == 3 * 6 * 3 * 3  # three stacked tables
    assert generic.curves.ticks.sum() > 1000
    assert_same_training(generic, compiled)


@pytest.mark.parametrize("tilings", [1, 3])
def test_paths_agree_on_guided_episodes_which_drive_the_guide(tmp_path, tilings):
    """Guided episodes drive the searched sequence, the same on both paths, and it finishes."""
    from macrolab.execution.training import guided_episodes

    learner = {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.5}
    generic, compiled = both_paths(
        tmp_path, learner, discretiser={**DISCRETISER, "tilings": tilings},
        training={"guide_share": 0.3},
    )  # fmt: skip
    assert_same_training(generic, compiled)
    guided = guided_episodes(11, 0, 24, 0.3)
    assert 0 < guided.sum() < 24
    np.testing.assert_array_equal(generic.guided, guided)
    np.testing.assert_array_equal(guided_episodes(11, 5, 19, 0.3), guided[5:])  # resume-proof
    times = generic.curves.section_time_s[guided]
    assert np.isfinite(times).all() and np.ptp(times) == 0.0  # the one guide, every time
    assert (generic.curves.decisions[guided] == generic.curves.decisions[guided][0]).all()


@pytest.mark.parametrize(
    "learner",
    [
        {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.5},
        {"name": "q_learning", "alpha": 0.3, "gamma": 0.998, "epsilon_start": 0.3},
    ],
    ids=["mc", "smdp-q"],
)
def test_paths_agree_on_exploring_starts(tmp_path, learner):
    """``training.exploring_starts``: a share of the episodes starts part-way along the section
    (the simulator's ``sample_start``), the same poses on both paths; guided episodes and the
    greedy evaluations start on the line."""
    from macrolab.execution.training import exploring_starts, guided_episodes
    from macrolab.simulators.track_driving.env import TrackDrivingEnv

    generic, compiled = both_paths(
        tmp_path, learner, training={"exploring_starts": 0.5, "guide_share": 0.2}
    )
    assert_same_training(generic, compiled)
    guided = guided_episodes(11, 0, 24, 0.2)
    env = TrackDrivingEnv(end_m=180.0, max_time_s=30.0)
    starts = exploring_starts(env, 11, 0, 24, 0.5, guided)
    exploring = np.array([pose is not None for pose in starts])
    np.testing.assert_array_equal(generic.exploring, exploring)
    np.testing.assert_array_equal(compiled.exploring, exploring)
    assert 0 < exploring.sum() < 24 and not (exploring & guided).any()
    assert exploring_starts(env, 11, 5, 19, 0.5, guided[5:]) == starts[5:]  # resume-proof
    progress = np.array([pose.progress_m for pose in starts if pose is not None])
    assert ((progress > 0.0) & (progress < 180.0)).all()
    # an exploring start sets off part-way: it reaches the end in fewer ticks than any
    # episode from the line that finished (those drive the whole 180 m)
    finished = generic.curves.finished
    from_line = finished & ~exploring
    if (finished & exploring).any() and from_line.any():
        assert (
            generic.curves.ticks[finished & exploring].min() < generic.curves.ticks[from_line].min()
        )
    assert np.array_equal(generic.from_the_line, ~exploring & ~guided)
    assert all(e.summary()["ticks"] > 0 for e in generic.evaluations)


def test_exploring_starts_on_a_simulator_that_cannot_is_one_line_before_any_episode():
    from macrolab.execution.training import train

    with pytest.raises(ConfigError, match="training.exploring_starts needs a simulator"):
        train(simulator={"name": "pymunk", "end_m": 180.0}, discretiser=DISCRETISER,
              reward=REWARD, learner={"name": "monte_carlo"},
              training={"episodes": 3, "progress": False, "exploring_starts": 0.5},
              library=driving_library(), seed=0)  # fmt: skip


def test_a_guide_that_cannot_finish_is_one_line_before_any_episode():
    from macrolab.errors import MacrolabError
    from macrolab.execution.training import train

    standing = MacroLibrary(("steer", "accel", "brake"), [driving_library().macros[3]])  # brake
    with pytest.raises(MacrolabError, match="the guide's search found no macro sequence"):
        train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=REWARD,
              learner={"name": "monte_carlo"},
              training={"episodes": 3, "progress": False, "guide_share": 0.5},
              library=standing, seed=0)  # fmt: skip


def test_paths_agree_when_the_car_drives_on_off_the_track(tmp_path):
    """With ``terminate_off_track: false`` both paths charge the penalty once per excursion."""
    simulator = {**SIMULATOR, "terminate_off_track": False, "max_time_s": 12.0}
    learner = {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.5}
    reward = {**REWARD, "off_track_penalty": 1000.0}  # an excursion shows in the return
    generic, compiled = both_paths(tmp_path, learner, simulator=simulator, reward=reward)
    assert (generic.curves.ret < -500).any()  # some episodes left the track...
    assert not generic.curves.off_track.any()  # ...and drove on: none ended by leaving it
    assert_same_training(generic, compiled)


def test_paths_agree_on_the_timeout_penalty(tmp_path):
    """``timeout_penalty`` (running out of time costs like leaving the track): both paths."""
    simulator = {**SIMULATOR, "max_time_s": 6.0}  # short: many episodes run out of time
    learner = {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.5}
    reward = {"name": "progress", "progress_per_m": 1.0, "off_track_penalty": 25.0,
              "timeout_penalty": 1000.0}  # fmt: skip
    generic, compiled = both_paths(tmp_path, learner, simulator=simulator, reward=reward)
    out_of_time = generic.curves.truncated
    assert out_of_time.any() and (generic.curves.ret[out_of_time] < -800).all()
    assert (generic.curves.ret[~out_of_time] > -800).all()
    assert_same_training(generic, compiled)


def test_paths_agree_when_a_stall_ends_episodes(tmp_path):
    """``simulator.stall_s``: the brake-and-coast macros stop the car, which ends the episode as
    leaving the track does (the off-track penalty, on that tick), the same on both paths."""
    simulator = {**SIMULATOR, "stall_s": 1.0, "stall_speed_mps": 2.0}
    learner = {"name": "monte_carlo", "gamma": 0.99, "epsilon_start": 0.8}
    reward = {"name": "progress", "progress_per_m": 1.0, "off_track_penalty": 1000.0}
    generic, compiled = both_paths(tmp_path, learner, simulator=simulator, reward=reward)
    stalled = generic.curves.off_track & (generic.curves.ret < -800)
    assert stalled.any()  # some episodes ended in a stall and were charged for it
    assert not generic.curves.truncated.any()  # none stood still until the time limit
    assert_same_training(generic, compiled)


def test_off_track_penalty_is_charged_once_per_excursion():
    """Full lock at speed leaves the track and stays off: one excursion, one penalty."""
    from macrolab import registry
    from macrolab.simulators.track_driving.env import TrackDrivingEnv

    def drive(penalty):
        env = TrackDrivingEnv(start_speed_mps=30.0, terminate_off_track=False, max_time_s=4.0)
        reward = registry.build("reward", {"name": "progress", "off_track_penalty": penalty})
        observation, info = env.reset(seed=0)
        reward.reset(observation, info)
        total, off_ticks = 0.0, 0
        for _ in range(150):
            observation, _, terminated, truncated, info = env.step(
                np.array([1.0, 1.0, 0.0], np.float32)
            )
            total += reward(observation, None, info, terminated, truncated)
            off_ticks += info["off_track"]
            if terminated or truncated:
                break
        return total, off_ticks, info["off_track_events"]

    with_penalty, off_ticks, events = drive(25.0)
    without, _, _ = drive(0.0)
    assert off_ticks > 20 * events >= 20  # off the track for many ticks...
    assert with_penalty == pytest.approx(without - 25.0 * events)  # ...charged once each time


def test_auto_picks_the_compiled_path_for_the_built_in_simulator(tmp_path):
    from macrolab.execution.training import train

    result = train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=REWARD,
                   learner={"name": "monte_carlo"}, training={"episodes": 3, "progress": False},
                   library=driving_library(), seed=0)  # fmt: skip
    assert result.path_used == "compiled"
    noisy = {**SIMULATOR, "action_noise_std": {"steer": 0.01}}
    result = train(simulator=noisy, discretiser=DISCRETISER, reward=REWARD,
                   learner={"name": "monte_carlo"}, training={"episodes": 2, "progress": False},
                   library=driving_library(), seed=0)  # fmt: skip
    assert result.path_used == "generic"


def test_a_plugin_subclass_that_overrides_behaviour_runs_on_the_generic_path(scratch_registry):
    """The compiled path runs a built-in's maths; a subclass's own methods must be called."""
    from macrolab.execution.learners import MonteCarlo
    from macrolab.execution.rewards import SectionTimeReward
    from macrolab.execution.training import train

    registry = scratch_registry

    @registry.register("reward", "_test_zero")
    class ZeroReward(SectionTimeReward):
        def __call__(self, observation, action, info, terminated, truncated) -> float:
            return 0.0

    @registry.register("learner", "_test_frozen")
    class FrozenMonteCarlo(MonteCarlo):
        def end_episode(self, decisions) -> None:
            return None

    @registry.register("learner", "_test_patient")
    class PatientMonteCarlo(MonteCarlo):  # only new defaults: still the built-in's maths
        def __init__(self, gamma: float = 0.97, **kwargs) -> None:
            super().__init__(gamma=gamma, **kwargs)

    def run(reward, learner, path="auto"):
        return train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=reward,
                     learner=learner, training={"episodes": 4, "progress": False, "path": path},
                     library=driving_library(), seed=0)  # fmt: skip

    zero_reward = {"name": "_test_zero", "time_cost_per_s": 1.0, "progress_per_m": 1.0,
                   "off_track_penalty": 10.0, "finish_bonus": 0.0}  # fmt: skip
    zero = run(zero_reward, {"name": "monte_carlo"})
    assert zero.path_used == "generic" and not zero.q.any()  # every return was 0
    frozen = run(REWARD, {"name": "_test_frozen"})
    assert frozen.path_used == "generic" and not frozen.visits.any()  # it never learnt
    assert run(REWARD, {"name": "_test_patient"}).path_used == "compiled"
    with pytest.raises(ConfigError, match="ZeroReward.__call__ overrides a built-in method"):
        run(zero_reward, {"name": "monte_carlo"}, path="compiled")


@pytest.mark.parametrize("exploring_starts", [0.0, 0.4], ids=["from-the-line", "exploring"])
def test_compiled_path_ctrl_c_then_resume_equals_uninterrupted(tmp_path, exploring_starts):
    import os
    import signal

    from macrolab.execution.training import TrainingInterrupted, train

    def run(name, **training):
        return train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=REWARD,
                     learner={"name": "monte_carlo", "epsilon_start": 0.4},
                     training={"episodes": 20, "eval_every": 10, "checkpoint_every": 10,
                               "max_episode_s": 30.0, "progress": False, "block_episodes": 4,
                               "exploring_starts": exploring_starts, **training},
                     library=driving_library(), seed=5, out_dir=tmp_path / name)  # fmt: skip

    whole = run("whole")

    def interrupt(metrics):
        if metrics.episode == 5:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(TrainingInterrupted) as caught:
        train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=REWARD,
              learner={"name": "monte_carlo", "epsilon_start": 0.4},
              training={"episodes": 20, "eval_every": 10, "checkpoint_every": 10,
                        "max_episode_s": 30.0, "progress": False, "block_episodes": 4,
                        "exploring_starts": exploring_starts},
              library=driving_library(), seed=5, out_dir=tmp_path / "cut",
              callbacks=[interrupt])  # fmt: skip
    assert caught.value.episode == 8  # the end of the block in which Ctrl-C arrived
    resumed = run("resumed", resume=str(caught.value.checkpoint))
    assert resumed.path_used == "compiled"
    np.testing.assert_array_equal(whole.q, resumed.q)
    np.testing.assert_array_equal(whole.curves.ret, resumed.curves.ret)
    np.testing.assert_array_equal(whole.exploring, resumed.exploring)
    assert whole.exploring.any() == (exploring_starts > 0)
    assert whole.final.summary() == resumed.final.summary()


def test_a_learner_that_changes_only_its_increment_runs_on_the_generic_path(scratch_registry):
    """``increment`` is the one step each learner owns in the shared update (move_towards):
    a subclass's own step must be used, so it cannot run the built-in's compiled maths."""
    from macrolab.execution.learners import MonteCarlo
    from macrolab.execution.training import train

    @scratch_registry.register("learner", "_test_half_step")
    class HalfStepMonteCarlo(MonteCarlo):
        def increment(self, error: float, n: int) -> float:
            return 0.5 * error

    def run(learner):
        return train(simulator=SIMULATOR, discretiser=DISCRETISER, reward=REWARD,
                     learner={"name": learner}, training={"episodes": 1, "progress": False},
                     library=driving_library(), seed=0)  # fmt: skip

    half, plain = run("_test_half_step"), run("monte_carlo")
    assert (half.path_used, plain.path_used) == ("generic", "compiled")
    # one episode, Q still 0 while it runs (Monte Carlo learns at its end): the same decisions
    np.testing.assert_array_equal(half.visits, plain.visits)
    visited = plain.visits > 0
    assert plain.q[visited].any()
    assert not np.array_equal(half.q[visited], plain.q[visited])  # but its own step
