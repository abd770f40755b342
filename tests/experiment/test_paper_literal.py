"""experiment=paper_literal, its switches, the tuning trials and the tuning protocol's picks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from macrolab.errors import ConfigError
from macrolab.experiment import tracking, tuning
from macrolab.experiment.human_macros import shipped_library_path, table1_library
from macrolab.experiment.pipeline import checked_settings, first_races, read_wheel
from macrolab.experiment.report import RunRecord
from macrolab.generation.stage import movement_divisors
from macrolab.primitives import Primitives
from macrolab.units import DEVICE_QUANTUM

TRIALS = ("baseline", "reward_time", "gamma_098", "gamma_1", "penalty_10", "penalty_50",
          "tilings_1", "epsilon_0", "epsilon_04", "library_alt")  # fmt: skip


@pytest.fixture
def compose_main():
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):

        def _compose(*overrides: str) -> dict:
            cfg = compose("config", overrides=list(overrides))
            return OmegaConf.to_container(cfg, resolve=False)

        yield _compose
    GlobalHydra.instance().clear()


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_paper_literal_is_the_paper_as_written(compose_main):
    for macros in ("pbd", "human_table1"):
        cfg = compose_main("experiment=paper_literal", f"macros={macros}")
        checked_settings(cfg)
        assert cfg["reward"]["name"] == "time_only" and cfg["reward"]["time_cost_per_s"] == 1.0
        # every finish beats every crash: the penalty exceeds the time an episode can cost
        assert cfg["reward"]["off_track_penalty"] > cfg["training"]["max_episode_s"]
        assert cfg["discretiser"]["tilings"] == 1
        learner = cfg["learner"]
        assert (learner["name"], learner["gamma"], learner["step_size"]) == (
            "monte_carlo",
            1.0,
            None,
        )
        assert learner["epsilon_start"] == learner["epsilon_end"] == 0.0 and learner["ucb_c"] == 0
        assert learner["initial_q"] == 0.0 and cfg["training"]["guide_share"] == 0.0
        assert cfg["macros"]["movement_scale"] == "device"
        assert cfg["macros"]["candidate_races"] == 1
        assert cfg["training"]["episodes"] == 8000 and cfg["k"] == 40
    # what it turns off, against the adapted method: exactly the documented deviations
    paper = _flat(compose_main("experiment=paper", "macros=pbd"))
    literal = _flat(compose_main("experiment=paper_literal", "macros=pbd"))
    changed = {k for k in paper.keys() | literal.keys() if paper.get(k) != literal.get(k)}
    assert changed - {"description", "tracking.experiment"} <= {
        "macros.movement_scale", "macros.candidate_races", "discretiser.tilings",
        "learner.gamma", "learner.epsilon_start", "reward.name", "reward.time_cost_per_s",
        "reward.off_track_penalty", "reward.progress_per_m", "reward.finish_bonus",
        "reward.unfinished_per_m",  # the time_only reward's own default (its schema shows it)
        "reward.timeout_penalty",  # the progress reward's key, which time_only has not
    }  # fmt: skip


def test_each_tuning_trial_changes_one_factor_for_both_arms(compose_main):
    prefixes = {"reward": "reward.", "gamma": "learner.gamma", "penalty": "reward.off_track",
                "tilings": "discretiser.tilings", "epsilon": "learner.epsilon_start",
                "library": "macros."}  # fmt: skip
    for macros in ("human_table1", "pbd"):
        base = _flat(compose_main("experiment=paper_untuned", f"macros={macros}", "+tune=baseline"))
        for trial in TRIALS[1:]:
            cfg = compose_main("experiment=paper_untuned", f"macros={macros}", f"+tune={trial}")
            checked_settings(cfg)
            flat = _flat(cfg)
            changed = {k for k in base.keys() | flat.keys() if base.get(k) != flat.get(k)}
            changed.discard("description")
            prefix = prefixes[tuning.trial_of(cfg["description"])[0]]
            assert changed and all(k.startswith(prefix) for k in changed), (trial, changed)


def test_the_tuning_sweep_runs_every_trial_on_both_arms_and_tuning_seeds_only(compose_main):
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(
            "config", ["experiment=paper_untuned", "sweep=tune"], return_hydra_config=True
        )
    params = cfg.hydra.sweeper.params
    assert params["+tune"].split(",") == list(TRIALS)
    assert params.macros == "human_table1,pbd"
    low, high = (int(v) for v in params.seed[len("range(") : -1].split(","))
    assert low >= 0 and high <= 5  # tuning seeds 0-4 only


def test_candidates_from_the_first_races():
    rows = np.arange(9)
    primitives = Primitives.from_arrays(np.zeros((9, 1)), np.full(9, 100), rows // 3, ("steer",))
    one = first_races(primitives, 1)
    assert len(one) == 3 and one.n_races == 1
    assert first_races(primitives, 5) is primitives and first_races(primitives, None) is primitives
    for bad in (0, -1, 1.5, True, "one"):
        with pytest.raises(ConfigError, match="macros.candidate_races"):
            first_races(primitives, bad)


def test_the_human_defined_wheel_read_on_the_pedals_scale(tmp_path):
    path = shipped_library_path()
    full = table1_library()
    reread = read_wheel(table1_library(), path, 50)
    steer = sorted({round(float(v), 6) for m in reread.macros for v in m.movements[:, 0]})
    assert steer == [-0.2, 0.0, 0.2]
    for a, b in zip(full.macros, reread.macros, strict=True):  # the pedals are unchanged
        assert np.array_equal(a.movements[:, 1:], b.movements[:, 1:])
    assert read_wheel(table1_library(), path, None).macros[0].movements[0, 0] == -1.0
    normalised = tmp_path / "lib.json"
    full.save(normalised)
    with pytest.raises(ConfigError, match="units: device"):
        read_wheel(table1_library(), normalised, 50)
    with pytest.raises(ConfigError, match="device_wheel_lock"):
        read_wheel(table1_library(), path, 0)
    assert json.loads(normalised.read_text())["macros"]


def test_diff_on_device_units_weighs_the_wheel_as_the_device_scale():
    primitives = Primitives.from_arrays(np.array([[0.1, 0.5, 0.0]]), np.array([100]))
    divisors = movement_divisors(primitives, "device")
    assert divisors.tolist() == [DEVICE_QUANTUM[n] for n in ("steer", "accel", "brake")]
    # a full wheel span (2 normalised) is 20 device units, a full pedal (1) 50: 0.4 of it
    assert (2 / divisors[0]) / (1 / divisors[1]) == pytest.approx(0.4)
    ranged = movement_divisors(primitives, "demonstrated_range")
    assert (2 / ranged[0]) / (1 / ranged[1]) == pytest.approx(2 * 0.5 / 0.1)
    with pytest.raises(ConfigError, match="device needs the driving movements"):
        movement_divisors(Primitives.from_arrays(np.zeros((1, 1)), [100], None, ("x",)), "device")


def _run(arm, trial, seed, time_s):
    description = "tune baseline" if trial == "baseline" else f"tune {trial}"
    done = math.isfinite(time_s)
    return RunRecord(f"{arm}{trial}{seed}", "", "FINISHED", {"arm": arm, "seed": str(seed)},
                     {"description": description, "training.max_episode_s": "60"},
                     {tracking.EVAL_COMPLETED: float(done),
                      tracking.EVAL_SECTION_TIME: time_s if done else math.nan})  # fmt: skip


def test_the_protocol_picks_per_arm_and_shared_by_the_same_rule():
    times = {  # trial: (human seeds, pbd seeds)
        "baseline": ((17.0, 17.2), (15.7, 15.9)),
        "penalty=10": ((16.8, 17.0), (16.5, math.nan)),  # helps human, costs PbD a run
        "penalty=50": ((17.4, 17.4), (15.5, 15.7)),  # helps PbD a little
        "tilings=1": ((17.1, 17.1), (16.2, 16.2)),  # helps neither
    }
    runs = [_run(arm, trial, seed, t) for trial, arms in times.items()
            for arm, values in zip(("human", "pbd"), arms, strict=True)
            for seed, t in enumerate(values)]  # fmt: skip
    table = tuning.scores(runs)
    by = {(s.arm, s.trial): s for s in table}
    assert by[("pbd", "penalty=10")].objective_s == pytest.approx((16.5 + 60.0) / 2)
    assert by[("pbd", "penalty=10")].finished == 1 and by[("human", "baseline")].runs == 2
    chosen = tuning.picks(table, ["human", "pbd"])
    assert chosen["human"] == {"penalty": "penalty=10", "tilings": "baseline"}
    assert chosen["pbd"] == {"penalty": "penalty=50", "tilings": "baseline"}
    # shared: penalty 50 costs human 2.0% and gains PbD 1.3%; penalty 10 costs PbD 140%
    assert chosen["shared"] == {"penalty": "baseline", "tilings": "baseline"}
    text = tuning.format_tuning(table, chosen)
    assert "human: penalty=10" in text and "shared: the base setting" in text


def test_paper_experiment_is_the_untuned_one_with_the_shared_tuned_setting(compose_main):
    for macros in ("human_table1", "pbd"):
        paper = _flat(compose_main("experiment=paper", f"macros={macros}"))
        shared = _flat(compose_main("experiment=paper_untuned", f"macros={macros}", "+tune=shared"))
        for flat in (paper, shared):
            for key in ("description", "tracking.experiment"):
                flat.pop(key)
        assert paper == shared
        assert (paper["learner.epsilon_start"], paper["reward.off_track_penalty"]) == (0.4, 50)
        assert paper["discretiser.tilings"] == 1


@pytest.mark.slow
def test_the_lean_runner_measures_what_the_main_job_measures(tmp_path, monkeypatch):
    from macrolab.experiment.pipeline import run_job

    monkeypatch.setenv("MACROLAB_ROOT", str(tmp_path))
    overrides = ["experiment=paper_untuned", "+tune=baseline", "macros=pbd", "seed=1",
                 "training.episodes=300", "training.eval_every=100", "demonstrator.races=1",
                 "evaluation.beam_search.enabled=false", "tracking=none"]  # fmt: skip
    row = tuning.run_one(overrides)
    settings = tuning.job_settings(overrides)
    settings["paths"]["output_dir"] = str(tmp_path / "job")
    job = run_job(settings)
    assert row["completed"] == bool(job.metrics[tracking.EVAL_COMPLETED])
    assert row["section_time_s"] == job.metrics.get(tracking.EVAL_SECTION_TIME)
    best = job.metrics["train/best_section_time_s"]
    assert row["best_train_s"] == (None if math.isnan(best) else best)
    assert row["lateral_dev_m"] == pytest.approx(
        job.metrics[tracking.EVAL_LATERAL_DEV], nan_ok=True
    )
    assert set(row["curve"]["greedy_at"]) == {"100", "200", "300"}
