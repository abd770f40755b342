"""The paper's claims in the report: verdicts, the two-run floor, bounded intervals, curves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from macrolab.experiment import report, tracking
from macrolab.experiment.report import Interval, RunRecord, bootstrap_difference, run_curve
from macrolab.experiment.tracking import JobTracker


def _record(arm, seed, time_s, *, completed=1.0, best=None, demo=15.0):
    metrics = {
        tracking.EVAL_SECTION_TIME: time_s,
        tracking.EVAL_COMPLETED: completed,
        tracking.DEMO_SECTION_TIME: demo,
        "demo/section_time_min_s": demo - 0.2,
        "train/best_section_time_s": time_s - 0.3 if best is None else best,
    }
    return RunRecord(f"{arm}{seed}", "", "FINISHED", {"arm": arm, "seed": str(seed)},
                     {"training.episodes": "2000", "training.max_episode_s": "60"}, metrics)  # fmt: skip


def _by_measure(claims):
    return {c.measure: c for c in claims}


def test_a_faster_treatment_is_reproduced_and_a_slower_one_contradicted():
    human = [_record("human", s, t) for s, t in enumerate([17.0, 17.2, 16.9, 17.1])]
    pbd = [_record("pbd", s, t) for s, t in enumerate([15.6, 15.8, 15.5, 15.7])]
    claims = _by_measure(report.paper_claims(human + pbd, {}))
    greedy = claims["greedy section time after training (finished runs)"]
    assert greedy.verdict == "reproduced"
    assert greedy.difference == pytest.approx(np.mean([15.6, 15.8, 15.5, 15.7]) - 17.05)
    assert greedy.p == pytest.approx(
        stats.ttest_ind([15.6, 15.8, 15.5, 15.7], [17.0, 17.2, 16.9, 17.1], equal_var=False).pvalue
    )
    assert greedy.low <= greedy.difference <= greedy.high < 0
    # against the demonstrator (15 s): the PbD agent is slower, significantly
    versus = claims["greedy section time vs the demonstrator's mean passage"]
    assert versus.verdict == "contradicted" and versus.test == "one-sample t"
    assert versus.p == pytest.approx(stats.ttest_1samp([15.6, 15.8, 15.5, 15.7], 15.0).pvalue)
    swapped = [_record("pbd", s, t) for s, t in enumerate([17.0, 17.2, 16.9, 17.1])]
    slow = _by_measure(report.paper_claims(swapped + [
        _record("human", s, t) for s, t in enumerate([15.6, 15.8, 15.5, 15.7])], {}))  # fmt: skip
    assert slow["greedy section time after training (finished runs)"].verdict == "contradicted"


def test_no_difference_is_not_reproduced():
    rng = np.random.default_rng(3)
    runs = [_record(arm, s, 16 + rng.normal(0, 0.4)) for arm in ("human", "pbd") for s in range(5)]
    claim = _by_measure(report.paper_claims(runs, {}))[
        "greedy section time after training (finished runs)"
    ]
    assert claim.p > 0.05 and claim.verdict == "not reproduced"


def test_fewer_than_two_finished_runs_print_no_difference_and_no_p_value():
    human = [_record("human", s, 17.0 + 0.1 * s) for s in range(3)]
    pbd = [_record("pbd", 0, 15.0)] + [
        _record("pbd", s, math.nan, completed=0.0, best=math.nan) for s in (1, 2)
    ]
    claims = report.paper_claims(human + pbd, {})
    greedy = _by_measure(claims)["greedy section time after training (finished runs)"]
    assert greedy.verdict.startswith("not tested: fewer than 2 finished runs")
    assert math.isnan(greedy.p) and math.isnan(greedy.difference)
    text = report.format_claims(claims)
    line = next(x for x in text.splitlines() if "greedy section time after training" in x)
    assert "p =" not in line and "difference" not in line and "one run has no spread" in line
    # the main table says why it prints no comparison, and no % for the lone finished run
    table = report.format_report(report.build_report(human + pbd))
    assert "pbd 1" in table and "no improvement or p-value" in table
    assert "vs demonstrator" not in table


def test_curves_give_convergence_and_early_time_claims():
    def curve(first_finish_episode, early_time, greedy_from):
        steps = np.arange(first_finish_episode, 2001, 10)
        times = np.linspace(early_time, 15.0, len(steps))
        evals = np.arange(500, 2001, 500)
        done = (evals >= greedy_from).astype(float)
        return run_curve(steps, times, evals, done, np.where(done > 0, 16.0, np.nan),
                         episodes=2000, limit_s=60.0)  # fmt: skip

    human = [_record("human", s, 17.0 + 0.1 * s) for s in range(4)]
    pbd = [_record("pbd", s, 15.6 + 0.1 * s) for s in range(4)]
    curves = {r.run_id: curve(50 + s, 18.0 + 0.1 * s, 500) for s, r in enumerate(human)}
    curves |= {r.run_id: curve(400 + s, 22.0 + 0.1 * s, 1500) for s, r in enumerate(pbd)}
    c = curves["pbd0"]
    assert c.first_greedy_finish == 1500 and c.greedy_at[500] == math.inf
    assert c.first_finish_s == pytest.approx(22.0)
    # the area: unfinished episodes (the first 399 and those between the logged ones) = 60 s
    assert 15.0 < c.training_mean_s < 60.0
    claims = _by_measure(report.paper_claims(human + pbd, curves))
    first = claims[
        "episodes until the greedy policy first finishes (never: counted as episodes + 1)"
    ]
    assert first.verdict == "contradicted" and first.test == "Mann-Whitney U"
    assert first.treatment_value == 1500 and first.baseline_value == 500
    at500 = claims["greedy section time after 500 episodes (unfinished: the episode limit)"]
    assert at500.treatment_value == 60.0 and at500.verdict == "contradicted"
    assert "greedy section time after 4,000 episodes (unfinished: the episode limit)" not in claims
    early = claims["time of the first training episode that finished"]
    assert early.verdict == "contradicted" and early.difference == pytest.approx(4.0)
    text = report.format_claims(list(claims.values()))
    assert "CONTRADICTED" in text and "[paper:" in text


def test_intervals_stay_inside_the_metric_range():
    skewed = [0.01, 0.02, 0.0, 0.9]  # a rate: the t interval would reach below 0
    low, high = stats.t.interval(0.95, 3, loc=np.mean(skewed), scale=stats.sem(skewed))
    assert low < 0
    bounded = Interval.of(skewed, bounds=(0.0, 1.0))
    assert bounded.low == 0.0 and bounded.high == pytest.approx(min(high, 1.0))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=12),
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=12),
)
def test_bootstrap_interval_of_rates_is_a_feasible_difference(a, b):
    low, high = bootstrap_difference(np.array(a), np.array(b), resamples=500)
    assert -1.0 <= low <= high <= 1.0
    assert min(a) - max(b) - 1e-12 <= low and high <= max(a) - min(b) + 1e-12
    assert bootstrap_difference(np.array(a), np.array(b), resamples=500) == (low, high)  # seeded


def test_curves_are_read_back_from_mlflow(mlflow_uri):
    for arm, offset in (("human", 0.0), ("pbd", 1.0)):
        for seed in range(2):
            tags = {"arm": arm, "seed": seed, "multirun": "/m"}
            with JobTracker(mlflow_uri, "claims", tags=tags) as t:
                t.log_params({"training": {"episodes": 1000, "max_episode_s": 60.0}})
                t.log_metrics({tracking.EVAL_SECTION_TIME: 16.0 + offset + 0.1 * seed,
                               tracking.EVAL_COMPLETED: 1.0})  # fmt: skip
                t.log_metric(tracking.TRAIN_SECTION_TIME, 20.0 + offset, 7)
                t.log_metric(tracking.TRAIN_SECTION_TIME, 18.0 + offset, 9)
                for step, done in ((500, 0.0), (1000, 1.0)):
                    t.log_metric("eval/progress_completed", done, step)
                    t.log_metric("eval/progress_section_time_s",
                                 16.0 + offset if done else math.nan, step)  # fmt: skip
    records = report.load_runs(mlflow_uri, "claims")
    curves = report.load_run_curves(mlflow_uri, records)
    assert len(curves) == 4
    c = next(curves[r.run_id] for r in records if r.key("arm") == "pbd")
    assert c.first_finish_s == 21.0 and c.first_greedy_finish == 1000
    assert c.greedy_at == {500: math.inf, 1000: 17.0}
    assert c.training_mean_s == pytest.approx((998 * 60.0 + 21.0 + 19.0) / 1000)
