"""Report statistics, on hand-made runs and on runs read back from a real MLflow store."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from macrolab.experiment import report, tracking
from macrolab.experiment.report import Interval, RunRecord, build_report, format_report
from macrolab.experiment.tracking import JobTracker


def _record(arm, seed, time_s, completed=1.0, lateral=1.0, zigzag=0.5, demo=15.0):
    return RunRecord(
        run_id=f"{arm}{seed}",
        run_name="",
        status="FINISHED",
        tags={"arm": arm, "seed": str(seed)},
        params={"k": "40"},
        metrics={
            tracking.EVAL_SECTION_TIME: time_s,
            tracking.EVAL_COMPLETED: completed,
            tracking.EVAL_LATERAL_DEV: lateral,
            tracking.EVAL_ZIGZAG: zigzag,
            tracking.DEMO_SECTION_TIME: demo,
        },
    )


def test_interval_matches_scipy():
    data = [13.1, 13.9, 14.2, 13.5, 13.7]
    got = Interval.of(data)
    low, high = stats.t.interval(0.95, len(data) - 1, loc=np.mean(data), scale=stats.sem(data))
    assert got.n == 5 and math.isclose(got.mean, np.mean(data))
    assert math.isclose(got.low, low) and math.isclose(got.high, high)
    assert Interval.of([]).n == 0 and Interval.of([1.0]).text() == "1.000"


def test_pbd_faster_is_significant_and_uncompleted_runs_are_excluded_from_time():
    human = [_record("human", s, t) for s, t in enumerate([16.0, 16.4, 15.8, 16.2, 16.1])]
    human.append(_record("human", 5, 99.0, completed=0.0))
    pbd = [_record("pbd", s, t) for s, t in enumerate([13.6, 13.4, 13.9, 13.5, 13.7])]
    built = build_report(human + pbd, experiment="paper")
    by_arm = {g.group: g for g in built.groups}
    assert by_arm["human"].runs == 6 and by_arm["human"].section_time_s.n == 5
    assert math.isclose(by_arm["human"].completion_rate, 5 / 6)
    c = built.comparison
    assert c is not None and c.significant
    expected = 100 * (
        np.mean([16.0, 16.4, 15.8, 16.2, 16.1]) - np.mean([13.6, 13.4, 13.9, 13.5, 13.7])
    )
    assert math.isclose(c.improvement_pct, expected / np.mean([16.0, 16.4, 15.8, 16.2, 16.1]))
    assert c.welch_p == pytest.approx(
        stats.ttest_ind(
            [13.6, 13.4, 13.9, 13.5, 13.7], [16.0, 16.4, 15.8, 16.2, 16.1], equal_var=False
        ).pvalue
    )
    assert c.vs_demonstrator_pct > 0
    text = format_report(built)
    for needed in (
        "human",
        "pbd",
        "16.032",
        "13.545",
        "significant",
        "demonstrator",
        "Mann-Whitney",
    ):
        assert needed in text


def test_no_difference_is_not_significant():
    rng = np.random.default_rng(0)
    runs = [_record(arm, s, 15 + rng.normal(0, 0.5)) for arm in ("human", "pbd") for s in range(3)]
    runs[0] = _record("human", 0, 15.0)
    c = build_report(runs).comparison
    assert c is not None and not (
        c.welch_p < 0.05 and c.mannwhitney_p < 0.05 and c.improvement_pct > 5
    )


def test_report_reads_runs_back_from_mlflow(tmp_path, mlflow_uri):
    uri = mlflow_uri
    for multirun in ("/sweep/a", "/sweep/b"):
        for arm, base in (("human", 16.0), ("pbd", 13.5)):
            for seed in range(2):
                with JobTracker(
                    uri, "exp", tags={"arm": arm, "seed": seed, "multirun": multirun}
                ) as t:
                    t.log_metrics(
                        {
                            tracking.EVAL_SECTION_TIME: base + 0.1 * seed,
                            tracking.EVAL_COMPLETED: 1.0,
                            tracking.DEMO_SECTION_TIME: 15.0,
                        }
                    )
                    t.log_series(tracking.TRAIN_SECTION_TIME, [20.0, 19.0, 18.0], first_step=1)
    assert report.latest_multirun(uri, "exp") == "/sweep/b"
    records = report.load_runs(uri, "exp", multirun="/sweep/b")
    assert len(records) == 4
    built = build_report(records, experiment="exp")
    assert [g.group for g in built.groups] == ["human", "pbd"]
    assert built.comparison is not None and built.comparison.improvement_pct > 10
    curves = report.load_curves(uri, records)
    assert set(curves) == {"human", "pbd"} and np.array_equal(curves["pbd"][0], [20.0, 19.0, 18.0])
    figure = report.comparison_figure(built, curves)
    figure.savefig(tmp_path / "comparison.png")
    assert (tmp_path / "comparison.png").stat().st_size > 1000
    with pytest.raises(Exception, match="no MLflow experiment 'nope'"):
        report.load_runs(uri, "nope")


def test_a_job_that_ran_again_in_its_multirun_counts_once(mlflow_uri):
    """A resumed sweep with a fixed folder logs its finished jobs again: the latest run of each
    job is the one the report reads, so no seed is counted twice."""
    for time_s in (16.0, 17.0):  # the same two jobs, logged by two invocations of one sweep
        for seed in range(2):
            with JobTracker(
                mlflow_uri, "again", run_name=f"macros=human_table1,seed={seed}",
                tags={"arm": "human", "seed": seed, "multirun": "/sweep/fixed"},
            ) as t:  # fmt: skip
                t.log_metrics({tracking.EVAL_SECTION_TIME: time_s + seed})
    with JobTracker(mlflow_uri, "again", tags={"arm": "human", "seed": 9}) as t:
        t.log_metrics({tracking.EVAL_SECTION_TIME: 30.0})  # a single job: no multirun, kept
    records = report.load_runs(mlflow_uri, "again")
    times = sorted(r.metrics[tracking.EVAL_SECTION_TIME] for r in records)
    assert times == [17.0, 18.0, 30.0]
    assert len(report.load_runs(mlflow_uri, "again", multirun="/sweep/fixed")) == 2


def test_groups_with_their_own_demonstrations_get_a_demonstrator_column():
    runs = []
    for skill, demo, base in (("0.8", 15.0, 15.6), ("0.5", 15.7, 15.3)):
        for seed in range(3):
            record = _record("pbd", seed, base + 0.1 * seed, demo=demo)
            record.params["demonstrator.skill"] = skill
            runs.append(record)
    built = build_report(runs, group_by=["arm", "params.demonstrator.skill"])
    assert [g.group for g in built.groups] == ["pbd 0.5", "pbd 0.8"]  # numeric order
    by_group = {g.group: g for g in built.groups}
    assert by_group["pbd 0.5"].vs_demonstrator_pct == pytest.approx(100 * (15.7 - 15.4) / 15.7)
    text = format_report(built)
    assert "demonstrator s, agent vs it" in text
    assert "15.700 1.9% shorter" in text and "15.000 4.7% longer" in text


def test_a_demonstration_per_run_is_compared_with_a_paired_test():
    human = [_record("human", s, 17.0 + 0.1 * s) for s in range(4)]
    demos = [14.9, 15.1, 15.0, 15.3]
    times = [14.7, 15.0, 14.8, 15.0]
    pbd = [_record("pbd", s, t, demo=d) for s, (t, d) in enumerate(zip(times, demos, strict=True))]
    c = build_report(human + pbd).comparison
    assert c is not None and c.vs_demonstrator_test == "paired"
    assert c.vs_demonstrator_p == pytest.approx(stats.ttest_rel(times, demos).pvalue)
    assert c.vs_demonstrator_pct == pytest.approx(
        100 * (np.mean(demos) - np.mean(times)) / np.mean(demos)
    )
    assert "paired t-test" in format_report(build_report(human + pbd))
    same = build_report(human + [_record("pbd", s, t) for s, t in enumerate(times)]).comparison
    assert same is not None and same.vs_demonstrator_test == "one-sample"
    assert same.vs_demonstrator_p == pytest.approx(stats.ttest_1samp(times, 15.0).pvalue)
    alone = format_report(build_report(pbd))  # no human-defined arm: still against the demonstrator
    assert "needs both arms" in alone and "pbd vs demonstrator" in alone and "paired" in alone


def test_the_report_sums_what_the_runs_cost():
    timed = [_record("human", 0, 16.0), _record("pbd", 0, 14.0), _record("pbd", 1, 14.1)]
    costs = [(100.0, 150.0), (200.0, 300.0), (60.0, math.nan)]
    for record, (wall, cpu) in zip(timed, costs, strict=True):
        record.metrics.update({"time/total_s": wall, "time/cpu_s": cpu})
    built = build_report([*timed, _record("human", 1, 16.2)], experiment="exp")
    assert built.compute == report.Compute(runs=4, wall_s=360.0, wall_runs=3, cpu_s=450.0,
                                           cpu_runs=2)  # fmt: skip
    assert ("compute: 3 of 4 runs timed, 0.10 h of job wall time (120 s a run), 0.12 CPU-hours "
            "over 2 runs (225 s a run") in " ".join(format_report(built).split())  # fmt: skip
    untimed = build_report([_record("human", 0, 16.0), _record("pbd", 0, 14.0)])
    assert untimed.compute.text() == "compute: 2 runs, no job times logged"
