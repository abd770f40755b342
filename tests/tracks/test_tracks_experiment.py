"""experiment=tracks: the composed sweep, the per-track report, no test from < 2 finished runs."""

from __future__ import annotations

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from macrolab.experiment import tracking
from macrolab.experiment.report import RunRecord, build_report, format_report
from macrolab.experiment.tracks import tracks_report_text


def _record(track: str, arm: str, seed: int, time_s: float, completed: float = 1.0) -> RunRecord:
    return RunRecord(
        run_id=f"{track}{arm}{seed}",
        run_name="",
        status="FINISHED",
        tags={"arm": arm, "seed": str(seed)},
        params={"simulator.track": track},
        metrics={
            tracking.EVAL_SECTION_TIME: time_s,
            tracking.EVAL_COMPLETED: completed,
            tracking.DEMO_SECTION_TIME: 15.0,
        },
    )


def test_one_finished_run_gives_no_improvement_and_no_p_value() -> None:
    records = [
        _record("a", "human", 0, 17.0),
        _record("a", "human", 1, 17.2),
        _record("a", "pbd", 0, 13.5),
        _record("a", "pbd", 1, 30.0, completed=0.0),
    ]
    text = format_report(build_report(records))
    assert "shorter section time" not in text and "p = " not in text
    assert "finished: human 2, pbd 1" in " ".join(text.split())  # the notes wrap at 100 columns


def test_a_table_per_track_and_a_summary() -> None:
    records = [
        _record(track, arm, seed, base + (0.0 if arm == "human" else -1.0) + 0.1 * seed)
        for track, base in (("e_track_5", 17.0), ("g-track-2", 20.0))
        for arm in ("human", "pbd")
        for seed in range(3)
    ] + [_record("corkscrew", "human", 0, 19.0), _record("corkscrew", "pbd", 0, 18.0)]
    text = tracks_report_text(records)
    assert text.count("macrolab report: tracks: ") == 3
    summary = text.split("macrolab tracks summary")[1]
    lines = {line.split()[0]: line for line in summary.splitlines()[3:6]}
    assert "PbD faster" in lines["g-track-2"] and "%" in lines["g-track-2"]
    assert "no test: needs >= 2 finished runs an arm" in lines["corkscrew"]
    assert "tested on 2 of 3 tracks; PbD faster on 2 of them" in summary


def test_the_tracks_experiment_composes() -> None:
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["experiment=tracks"], return_hydra_config=True)
    GlobalHydra.instance().clear()
    params = cfg.hydra.sweeper.params
    tracks = str(params["simulator.track"]).split(",")
    assert tracks[0] == "e_track_5" and len(tracks) == 5
    # the report's seeds are 10-19, which no choice saw (the tuning used seeds 0-2)
    assert str(params["seed"]) == "range(10,20)"
    assert cfg.simulator.section == "default"
    assert cfg.hydra.callbacks.macrolab_tracking._target_.endswith("TracksCallback")


def test_both_arms_get_the_same_learner_budget() -> None:
    """12,000 episodes, epsilon over 9,000, for either arm (no setting per arm or per track)."""
    budgets = []
    for macros in ("human_table1", "pbd"):
        GlobalHydra.instance().clear()
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            cfg = compose("config", overrides=["experiment=tracks", f"macros={macros}"])
        GlobalHydra.instance().clear()
        budgets.append((cfg.training.episodes, cfg.learner.epsilon_decay_episodes, cfg.learner))
    assert budgets[0] == budgets[1]
    assert budgets[0][:2] == (12000, 9000)
