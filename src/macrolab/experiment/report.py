"""The comparison report: per arm across seeds, from the MLflow runs of an experiment.

:func:`load_runs` reads runs with ``MlflowClient.search_runs``; :func:`summarise` computes, per
group (``arm`` by default), the greedy evaluation's section time (mean with a 95% t interval),
completion rate, lateral deviation from the demonstrator's path, zigzag, and the best training
episode; :func:`compare` tests PbD against human-defined macros (Welch's t-test and
Mann-Whitney U, two-sided) and the PbD agent against the demonstrator's own time (one-sample
when every run learnt from the same demonstration, paired per run when they differ, as in a
sweep of ``demo_seed``); when groups learnt from different demonstrations (a sweep of the
demonstrator's skill) each group gets its own demonstrator column;
:func:`format_report` prints it beside the paper's figures; :func:`comparison_figure` draws it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.experiment import tracking

#: The paper's figures (Sung & Cho, Section 4): the human-defined agent's time after 8,000
#: episodes, the PbD agent's training minimum ("decreased to a minimum of 13.545 sec"), the
#: human subject's time on the section.
PAPER_HUMAN_DEFINED_S = 16.032
PAPER_PBD_S = 13.545
PAPER_DEMONSTRATOR_S = 15.0
PAPER_IMPROVEMENT_PCT = 100.0 * (PAPER_HUMAN_DEFINED_S - PAPER_PBD_S) / PAPER_HUMAN_DEFINED_S
PAPER_VS_DEMONSTRATOR_PCT = 100.0 * (PAPER_DEMONSTRATOR_S - PAPER_PBD_S) / PAPER_DEMONSTRATOR_S

#: Greedy evaluations at these episode counts are compared (where the runs evaluated them).
CLAIM_EPISODES = (500, 1000, 2000, 4000)
#: Bootstrap resamples for the claims' intervals (seeded: the same runs give the same table).
BOOTSTRAP_RESAMPLES = 10_000
#: Below this many usable runs in an arm no difference, interval or p-value is printed: a
#: two-sample test needs a spread on both sides, and one run has none.
MIN_RUNS_PER_ARM = 2
#: The significance level of the verdicts.
ALPHA = 0.05


@dataclass(frozen=True)
class RunRecord:
    """The parts of one MLflow run the report needs."""

    run_id: str
    run_name: str
    status: str
    tags: dict[str, str]
    params: dict[str, str]
    metrics: dict[str, float]

    def key(self, name: str) -> str:
        """A grouping value: ``params.<key>`` reads a param, anything else a tag."""
        if name.startswith("params."):
            return self.params.get(name[len("params.") :], "?")
        return self.tags.get(name, "?")

    def metric(self, name: str) -> float:
        """A final metric value, NaN when the run has none."""
        return float(self.metrics.get(name, math.nan))


def load_runs(
    uri: str,
    experiment: str,
    *,
    multirun: str | None = None,
    filter_string: str = "",
    finished_only: bool = True,
) -> list[RunRecord]:
    """Runs of ``experiment`` (optionally only one multirun's), oldest first.

    A job counts once: when one multirun holds several runs of the same job (its tag and run
    name), as a resumed sweep with a fixed folder does (``experiment=paper_torcs`` re-logs its
    finished jobs when it continues the others), only the latest is kept, so no seed is counted
    twice in the statistics."""
    from macrolab.errors import MacrolabError

    mlflow_client = tracking.client(uri)
    found = mlflow_client.get_experiment_by_name(experiment)
    if found is None:
        names = [e.name for e in mlflow_client.search_experiments()]
        raise MacrolabError(
            f"no MLflow experiment {experiment!r} at {uri}; experiments there: "
            f"{', '.join(names) or '(none)'}"
        )
    clauses = [filter_string] if filter_string else []
    if multirun:
        clauses.append(f"tags.{tracking.MULTIRUN_TAG} = '{multirun}'")
    if finished_only:
        clauses.append("attributes.status = 'FINISHED'")
    records: list[RunRecord] = []
    page_token = None
    while True:
        page = mlflow_client.search_runs(
            [found.experiment_id],
            filter_string=" and ".join(clauses),
            max_results=1000,
            order_by=["attributes.start_time ASC"],
            page_token=page_token,
        )
        for run in page:
            if run.data.tags.get(tracking.RUN_KIND_TAG) == "multirun":
                continue  # a multirun's parent run: it holds the report, not a job
            records.append(
                RunRecord(
                    run_id=run.info.run_id,
                    run_name=run.info.run_name or "",
                    status=run.info.status,
                    tags=dict(run.data.tags),
                    params=dict(run.data.params),
                    metrics=dict(run.data.metrics),
                )
            )
        page_token = page.token
        if not page_token:
            break
    return _latest_run_per_job(records)


def _latest_run_per_job(records: list[RunRecord]) -> list[RunRecord]:
    """``records`` (oldest first) without the earlier runs of a job that ran again in the same
    multirun; runs outside a multirun, or without a name, are all kept."""
    latest: dict[tuple[str, str], int] = {}
    for index, record in enumerate(records):
        multirun = record.tags.get(tracking.MULTIRUN_TAG)
        if multirun and record.run_name:
            latest[(multirun, record.run_name)] = index
    kept = set(latest.values())
    return [
        record
        for index, record in enumerate(records)
        if not (record.tags.get(tracking.MULTIRUN_TAG) and record.run_name) or index in kept
    ]


def latest_multirun(uri: str, experiment: str) -> str | None:
    """The ``multirun`` tag of the most recently started finished run, if any."""
    mlflow_client = tracking.client(uri)
    found = mlflow_client.get_experiment_by_name(experiment)
    if found is None:
        return None
    runs = mlflow_client.search_runs(
        [found.experiment_id],  # a job of a multirun (a single job has no multirun tag)
        filter_string=f"attributes.status = 'FINISHED' and tags.{tracking.MULTIRUN_TAG} LIKE '%'",
        max_results=1,
        order_by=["attributes.start_time DESC"],
    )
    return runs[0].data.tags.get(tracking.MULTIRUN_TAG) if runs else None


def load_curves(
    uri: str,
    records: Sequence[RunRecord],
    metric: str = tracking.TRAIN_SECTION_TIME,
    group_by: Sequence[str] = ("arm",),
) -> dict[str, list[np.ndarray]]:
    """Per-episode curves by group: one float64 array per run, NaN where nothing was measured.

    Every episode, from the run's curves artifact (:data:`tracking.CURVES_ARTIFACT`); a run
    without one (logged by other code) gives its metric history (the logged points).
    """
    mlflow_client = tracking.client(uri)
    curves: dict[str, list[np.ndarray]] = {}
    for record in records:
        curve = _artifact_curve(mlflow_client, record.run_id, metric)
        if curve is None:
            curve = _history_curve(mlflow_client, record.run_id, metric)
        if curve is not None:
            curves.setdefault(_group_name(record, group_by), []).append(curve)
    return curves


#: the per-episode curves artifact's array behind each curve metric (NaN where not finished)
_CURVE_ARRAYS = {
    tracking.TRAIN_SECTION_TIME: "section_time_s",
    tracking.TRAIN_RETURN: "ret",
    tracking.TRAIN_OFF_TRACK: "off_track",
}


def _artifact_curve(mlflow_client: Any, run_id: str, metric: str) -> np.ndarray | None:
    import tempfile

    name = _CURVE_ARRAYS.get(metric)
    folder, _, file_name = tracking.CURVES_ARTIFACT.rpartition("/")
    if name is None or file_name not in {
        Path(a.path).name for a in mlflow_client.list_artifacts(run_id, folder)
    }:
        return None
    with tempfile.TemporaryDirectory() as scratch:
        local = mlflow_client.download_artifacts(run_id, tracking.CURVES_ARTIFACT, scratch)
        with np.load(local) as arrays:
            values = np.asarray(arrays[name], dtype=np.float64)
            if name == "section_time_s":
                values = np.where(arrays["finished"], values, np.nan)
    return values


def _history_curve(mlflow_client: Any, run_id: str, metric: str) -> np.ndarray | None:
    history = mlflow_client.get_metric_history(run_id, metric)
    if not history:
        return None
    steps = np.array([m.step for m in history], dtype=np.int64)
    values = np.array([m.value for m in history], dtype=np.float64)
    counted = steps >= 1  # step = episode, counted from 1; a step 0 is no episode
    curve = np.full(max(int(steps.max()), 0), np.nan)
    curve[steps[counted] - 1] = values[counted]
    return curve


@dataclass(frozen=True)
class Interval:
    """A sample mean with its two-sided 95% Student-t interval."""

    n: int
    mean: float
    low: float
    high: float
    std: float

    @classmethod
    def of(cls, values: Iterable[float], bounds: tuple[float, float] = (0.0, math.inf)) -> Interval:
        """The interval over the finite values (NaN fields when there are none).

        ``bounds``: the metric's range; the interval is cut to it (a time, a distance or a rate
        cannot go below 0, which a t interval of a small skewed sample can reach).
        """
        from scipy import stats

        data = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
        n = len(data)
        if n == 0:
            return cls(0, math.nan, math.nan, math.nan, math.nan)
        mean = float(data.mean())
        if n == 1:
            return cls(1, mean, math.nan, math.nan, math.nan)
        std = float(data.std(ddof=1))
        half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
        low, high = max(mean - half, bounds[0]), min(mean + half, bounds[1])
        return cls(n, mean, low, high, std)

    def text(self, digits: int = 3) -> str:
        """``mean [low, high]`` (or just the mean, or ``-``)."""
        if self.n == 0:
            return "-"
        if not np.isfinite(self.low):
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@dataclass(frozen=True)
class GroupSummary:
    """One arm (or one sweep value) across its seeds."""

    group: str
    runs: int
    section_time_s: Interval
    completion_rate: float
    lateral_dev_m: Interval
    zigzag_per_s: Interval
    best_train_section_time_s: Interval
    demonstrator_section_time_s: float
    library_best_s: Interval | None = None
    section_times: tuple[float, ...] = field(repr=False, default=())
    #: The demonstrator's time of each completed run's demonstration (aligned with section_times).
    demonstrator_times: tuple[float, ...] = field(repr=False, default=())

    def paired_demonstrator_times(self) -> tuple[np.ndarray, np.ndarray]:
        """(section times, their demonstrations' times), runs with a known demonstrator only."""
        times = np.asarray(self.section_times, dtype=np.float64)
        demos = np.asarray(self.demonstrator_times, dtype=np.float64)
        known = np.isfinite(demos)
        return times[known], demos[known]

    @property
    def vs_demonstrator_pct(self) -> float:
        """How much shorter the agents' mean time is than their demonstrators' (%; NaN: unknown)."""
        times, demos = self.paired_demonstrator_times()
        if len(times) == 0:
            return math.nan
        return float(100.0 * (demos.mean() - times.mean()) / demos.mean())


@dataclass(frozen=True)
class Comparison:
    """Treatment (PbD) against baseline (human-defined) on the evaluation section time."""

    baseline: str
    treatment: str
    improvement_pct: float
    welch_t: float
    welch_p: float
    mannwhitney_u: float
    mannwhitney_p: float
    vs_demonstrator_pct: float
    vs_demonstrator_p: float
    #: "one-sample" (one demonstration for every run) or "paired" (a demonstration per run).
    vs_demonstrator_test: str = "one-sample"

    @property
    def significant(self) -> bool:
        """Both tests below 0.05 and the treatment faster."""
        return self.improvement_pct > 0 and self.welch_p < 0.05 and self.mannwhitney_p < 0.05


@dataclass(frozen=True)
class Compute:
    """What the runs cost: each job's wall time (``time/total_s``) and CPU time (``time/cpu_s``,
    its simulator processes included), its training before a stop included when it was resumed,
    summed over the runs that logged them."""

    runs: int
    wall_s: float
    wall_runs: int
    cpu_s: float
    cpu_runs: int

    @classmethod
    def of(cls, records: Sequence[RunRecord]) -> Compute:
        """The sums over ``records`` (a run without a figure is left out of that sum)."""
        wall = [r.metric("time/total_s") for r in records]
        cpu = [r.metric("time/cpu_s") for r in records]
        wall, cpu = [w for w in wall if np.isfinite(w)], [c for c in cpu if np.isfinite(c)]
        return cls(len(records), float(sum(wall)), len(wall), float(sum(cpu)), len(cpu))

    def text(self) -> str:
        """One line: the totals and the mean per run, in hours and seconds."""
        if self.wall_runs == 0:
            return f"compute: {self.runs} runs, no job times logged"
        line = (f"compute: {self.wall_runs} of {self.runs} runs timed, {self.wall_s / 3600:.2f} h "
                f"of job wall time ({self.wall_s / self.wall_runs:.0f} s a run)")  # fmt: skip
        if self.cpu_runs:
            line += (f", {self.cpu_s / 3600:.2f} CPU-hours over {self.cpu_runs} runs "
                     f"({self.cpu_s / self.cpu_runs:.0f} s a run, simulator processes included)")  # fmt: skip
        return line


@dataclass(frozen=True)
class Report:
    """Everything the table prints."""

    experiment: str
    group_by: tuple[str, ...]
    groups: tuple[GroupSummary, ...]
    comparison: Comparison | None
    compute: Compute | None = None


def _group_name(record: RunRecord, group_by: Sequence[str]) -> str:
    return " ".join(record.key(name) for name in group_by)


def summarise(
    records: Sequence[RunRecord], group_by: Sequence[str] = ("arm",)
) -> list[GroupSummary]:
    """Per-group statistics, groups in order of first appearance (baseline arms first)."""
    groups: dict[str, list[RunRecord]] = {}
    for record in records:
        groups.setdefault(_group_name(record, group_by), []).append(record)
    summaries = []
    for name, members in groups.items():
        completed = [r.metric(tracking.EVAL_COMPLETED) for r in members]
        finished = [r for r in members if r.metric(tracking.EVAL_COMPLETED) >= 0.5]
        times = [r.metric(tracking.EVAL_SECTION_TIME) for r in finished]
        demo = [r.metric(tracking.DEMO_SECTION_TIME) for r in members]
        demo = [d for d in demo if np.isfinite(d)]
        summaries.append(
            GroupSummary(
                group=name,
                runs=len(members),
                section_time_s=Interval.of(times),
                completion_rate=float(np.nanmean(completed)) if completed else math.nan,
                lateral_dev_m=Interval.of(r.metric(tracking.EVAL_LATERAL_DEV) for r in members),
                zigzag_per_s=Interval.of(r.metric(tracking.EVAL_ZIGZAG) for r in members),
                best_train_section_time_s=Interval.of(
                    r.metric("train/best_section_time_s") for r in members
                ),
                demonstrator_section_time_s=float(np.mean(demo)) if demo else math.nan,
                library_best_s=Interval.of(r.metric("macros/beam_section_time_s") for r in members),
                section_times=tuple(times),
                demonstrator_times=tuple(r.metric(tracking.DEMO_SECTION_TIME) for r in finished),
            )
        )
    summaries.sort(key=lambda s: _group_order(s.group))
    return summaries


def _group_order(group: str) -> tuple[Any, ...]:
    """Human-defined first, then PbD, then the rest; sweep values in numeric order."""
    arm, *values = group.split(" ")
    arm_rank = {"human": 0, "pbd": 1}.get(arm, 2)

    def value_key(text: str) -> tuple[int, float, str]:
        try:
            return (0, float(text), "")
        except ValueError:
            return (1, 0.0, text)

    return (arm_rank, arm, *(value_key(v) for v in values))


def compare(
    groups: Sequence[GroupSummary], *, baseline: str = "human", treatment: str = "pbd"
) -> Comparison | None:
    """Welch's t-test and Mann-Whitney U on the section times; None unless both arms have >= 2."""
    from scipy import stats

    by_name = {g.group: g for g in groups}
    if baseline not in by_name or treatment not in by_name:
        return None
    base, treat = by_name[baseline], by_name[treatment]
    a, b = np.asarray(base.section_times), np.asarray(treat.section_times)
    if len(a) < MIN_RUNS_PER_ARM or len(b) < MIN_RUNS_PER_ARM:
        return None
    welch = stats.ttest_ind(b, a, equal_var=False)
    mwu = stats.mannwhitneyu(b, a, alternative="two-sided")
    improvement = 100.0 * (a.mean() - b.mean()) / a.mean()
    vs_demo, vs_demo_p, test = versus_demonstrator(treat)
    return Comparison(
        baseline=baseline,
        treatment=treatment,
        improvement_pct=float(improvement),
        welch_t=float(welch.statistic),
        welch_p=float(welch.pvalue),
        mannwhitney_u=float(mwu.statistic),
        mannwhitney_p=float(mwu.pvalue),
        vs_demonstrator_pct=vs_demo,
        vs_demonstrator_p=vs_demo_p,
        vs_demonstrator_test=test,
    )


def versus_demonstrator(group: GroupSummary) -> tuple[float, float, str]:
    """(% shorter than the demonstrators, two-sided p, "one-sample" or "paired") of a group.

    One demonstration for every run: a one-sample t-test against its time. A demonstration per
    run (``demo_seed`` swept inside the group): a paired t-test, run against its own demonstrator.
    """
    from scipy import stats

    times, demos = group.paired_demonstrator_times()
    paired = len(times) >= 2 and np.ptp(demos) > 1e-9
    p = math.nan
    if paired:
        p = float(stats.ttest_rel(times, demos).pvalue)
    elif len(times) >= 2 and times.std() > 0:
        p = float(stats.ttest_1samp(times, demos[0]).pvalue)
    return group.vs_demonstrator_pct, p, "paired" if paired else "one-sample"


def build_report(
    records: Sequence[RunRecord],
    *,
    experiment: str = "",
    group_by: Sequence[str] = ("arm",),
    baseline: str = "human",
    treatment: str = "pbd",
) -> Report:
    """Summaries plus the comparison (when grouping by arm)."""
    groups = summarise(records, group_by)
    comparison = compare(groups, baseline=baseline, treatment=treatment)
    return Report(experiment, tuple(group_by), tuple(groups), comparison, Compute.of(records))


def _mean_text(interval: Interval | None, digits: int = 3) -> str:
    if interval is None or interval.n == 0:
        return "-"
    return f"{interval.mean:.{digits}f}"


def _p(value: float) -> str:
    if not np.isfinite(value):
        return "-"
    return f"{value:.2g}" if value >= 1e-4 else f"{value:.1e}"


def _demonstrator_text(group: GroupSummary) -> str:
    if not np.isfinite(group.demonstrator_section_time_s):
        return "-"
    pct = group.vs_demonstrator_pct if group.section_time_s.n >= MIN_RUNS_PER_ARM else math.nan
    relation = (
        "" if not np.isfinite(pct) else f" {abs(pct):.1f}% {'shorter' if pct >= 0 else 'longer'}"
    )
    return f"{group.demonstrator_section_time_s:.3f}{relation}"


def _versus_demonstrator_line(group: str, pct: float, p: float, test: str) -> str:
    relation = f"{pct:.1f}% shorter" if pct >= 0 else f"{-pct:.1f}% longer"
    return f"{group} vs demonstrator: {relation} than the demonstrator's own time ({test} t-test p = {_p(p)})"


#: The report's width: it fits a 100-column terminal (and the README's tables).
REPORT_COLUMNS = 100


def _comparison_notes(report: Report) -> list[str]:
    """The report's lines on the comparison: its tests, or why none was made."""
    c = report.comparison
    notes: list[str] = []
    if c is not None:
        verdict = "significant" if c.significant else "NOT significant"
        notes.append(
            f"{c.treatment} vs {c.baseline}: {c.improvement_pct:.1f}% "
            f"{'shorter' if c.improvement_pct >= 0 else 'LONGER'} section time "
            f"(Welch t = {c.welch_t:.2f}, p = {_p(c.welch_p)}; Mann-Whitney U = "
            f"{c.mannwhitney_u:.0f}, p = {_p(c.mannwhitney_p)}): {verdict} at 0.05"
        )
        if np.isfinite(c.vs_demonstrator_pct):
            notes.append(
                _versus_demonstrator_line(
                    c.treatment, c.vs_demonstrator_pct, c.vs_demonstrator_p, c.vs_demonstrator_test
                )
            )
    elif {"human", "pbd"} & {g.group for g in report.groups}:
        finished = {g.group: len(g.section_times) for g in report.groups}
        notes.append(
            f"comparison: not made: it needs both arms (human, pbd) with >= {MIN_RUNS_PER_ARM} "
            f"finished runs each (finished: human {finished.get('human', 0)}, pbd "
            f"{finished.get('pbd', 0)}); no improvement or p-value is given from fewer, as one "
            "run has no spread to test against"
        )
        pbd = next((g for g in report.groups if g.group == "pbd"), None)
        if (
            pbd is not None
            and len(pbd.section_times) >= MIN_RUNS_PER_ARM
            and np.isfinite(pbd.vs_demonstrator_pct)
        ):
            notes.append(_versus_demonstrator_line(pbd.group, *versus_demonstrator(pbd)))
    return notes


def format_report(report: Report) -> str:
    """The table as text, at most :data:`REPORT_COLUMNS` wide (one screen).

    The section time carries its 95% interval; lateral deviation, zigzag, the best training
    episode and what the macros allow are means over the group's runs (their intervals are
    in ``report.json``).
    """
    import textwrap

    group_label = "/".join(name.rsplit(".", 1)[-1] for name in report.group_by)
    width = max([14, len(group_label) + 1] + [len(g.group) + 1 for g in report.groups])
    demo = [g.demonstrator_section_time_s for g in report.groups]
    demo = [d for d in demo if np.isfinite(d)]
    per_group_demo = len({round(d, 6) for d in demo}) > 1
    header = (
        f"{group_label:<{width}}{'runs':>5}  {'section time s [95% CI]':<25}{'done':>5}"
        f"{'lateral m':>11}{'zigzag/s':>10}{'best train s':>14}{'allows s':>10}"
    )
    lines = [f"macrolab report: {report.experiment}", header, "-" * len(header)]
    for g in report.groups:
        lines.append(
            f"{g.group:<{width}}{g.runs:>5}  {g.section_time_s.text():<25}"
            f"{g.completion_rate:>5.0%}{_mean_text(g.lateral_dev_m, 2):>11}"
            f"{_mean_text(g.zigzag_per_s, 2):>10}{_mean_text(g.best_train_section_time_s):>14}"
            f"{_mean_text(g.library_best_s):>10}"
        )
    if demo and not per_group_demo:
        lines.append(
            f"{'demonstrator':<{width}}{'':>5}  {np.mean(demo):<25.3f}(the scripted driver's own "
            "mean time)"
        )
    if per_group_demo:
        lines += ["", f"{group_label:<{width}}demonstrator s, agent vs it"]
        lines += [f"{g.group:<{width}}{_demonstrator_text(g)}" for g in report.groups]
    notes = _comparison_notes(report)
    notes.append(
        "(done: runs whose greedy run finished; lateral m: mean distance from the demonstrator's "
        "line; best train s: the fastest training episode, the paper's 'minimum'; allows s: the "
        "fastest finish a beam and a cell search over macro sequences find, i.e. what the library "
        "permits)"
    )
    notes.append(
        f"paper (Sung & Cho): human-defined {PAPER_HUMAN_DEFINED_S:.3f} s after 8,000 episodes, "
        f"PbD {PAPER_PBD_S:.3f} s its training minimum (compare it with 'best train s', not the "
        f"greedy mean; its {PAPER_IMPROVEMENT_PCT:.1f}% sets one against the other), human "
        f"subject {PAPER_DEMONSTRATOR_S:.0f} s (PbD's minimum {PAPER_VS_DEMONSTRATOR_PCT:.1f}% "
        "shorter); one run each, no test"
    )
    if report.compute is not None:
        notes.append(report.compute.text())
    lines.append("")
    for note in notes:
        lines += textwrap.wrap(note, REPORT_COLUMNS, subsequent_indent="  ", break_on_hyphens=False)
    return "\n".join(lines)


def report_dict(report: Report) -> dict[str, Any]:
    """The report as plain data (for JSON output and the notebook)."""
    from dataclasses import asdict

    return asdict(report)


def write_report_files(out: Path, report: Report, text: str) -> None:
    """``report.txt`` (the printed table) and ``report.json`` in ``out``, each written whole."""
    import json

    from macrolab.files import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "report.txt", text + "\n")
    atomic_write_text(out / "report.json", json.dumps(report_dict(report), indent=2, default=str))


def comparison_figure(
    report: Report, curves: Mapping[str, Sequence[np.ndarray]] | None = None
) -> Any:
    """Section time per arm (dots per seed, mean and 95% CI, paper's values as marks).

    ``curves`` (group -> one per-episode section-time array per seed) adds the learning curves
    beside it, as the paper's Fig. 5.
    """
    from macrolab.plotting import pyplot

    plt = pyplot()
    ncols = 2 if curves else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.5 * ncols, 4.2), squeeze=False)
    ax = axes[0, 0]
    paper = {"human": PAPER_HUMAN_DEFINED_S, "pbd": PAPER_PBD_S}
    for i, g in enumerate(report.groups):
        jitter = np.linspace(-0.12, 0.12, max(len(g.section_times), 1))[: len(g.section_times)]
        ax.plot(i + jitter, g.section_times, "o", alpha=0.6, label=None)
        s = g.section_time_s
        if s.n:
            err = [[s.mean - s.low], [s.high - s.mean]] if np.isfinite(s.low) else None
            ax.errorbar(i + 0.3, s.mean, yerr=err, fmt="s", color="black", capsize=4)
        if g.group in paper:
            ax.plot(i + 0.45, paper[g.group], "D", color="tab:red", mfc="none")
    demo = [g.demonstrator_section_time_s for g in report.groups]
    if len({round(d, 6) for d in demo if np.isfinite(d)}) > 1:  # a demonstrator per group
        for i, d in enumerate(demo):
            label = "demonstrator (ours)" if i == 0 else None
            ax.hlines(d, i - 0.35, i + 0.55, ls="--", color="gray", label=label)
    elif any(np.isfinite(demo)):
        ax.axhline(np.nanmean(demo), ls="--", color="gray", label="demonstrator (ours)")
    ax.axhline(PAPER_DEMONSTRATOR_S, ls=":", color="tab:red", label="human subject (paper)")
    ax.plot([], [], "s", color="black", label="mean, 95% CI")
    ax.plot([], [], "D", color="tab:red", mfc="none", label="paper")
    ax.set_xticks(range(len(report.groups)), [g.group for g in report.groups])
    ax.set_ylabel("evaluation section time [s]")
    ax.set_title("Section time after training, per seed")
    ax.legend(fontsize=8)
    if curves:
        from macrolab.experiment.figures import plot_section_time_curves

        plot_section_time_curves(axes[0, 1], curves)
    fig.tight_layout()
    return fig


# -- the paper's claims, each measured and tested --------------------------------------------


@dataclass(frozen=True)
class RunCurve:
    """What one run's training curves say about how it learnt (from its metric histories).

    ``first_greedy_finish`` is the number of episodes trained at the first greedy evaluation
    that finished (``inf``: none did); ``greedy_at`` the greedy section time after N episodes
    (``inf``: that evaluation did not finish; absent: not evaluated); ``training_mean_s`` the
    mean section time over every training episode, an unfinished one counted as the episode
    limit (the area under the training curve divided by the episodes); ``first_finish_s`` the
    time of the first training episode that finished (the paper's "initial running time").
    """

    episodes: int
    limit_s: float
    first_greedy_finish: float
    greedy_at: dict[int, float]
    training_mean_s: float
    first_finish_s: float


def run_curve(
    train_steps: np.ndarray,
    train_times: np.ndarray,
    eval_steps: np.ndarray,
    eval_completed: np.ndarray,
    eval_times: np.ndarray,
    *,
    episodes: int,
    limit_s: float,
) -> RunCurve:
    """A :class:`RunCurve` from metric histories (steps as logged: episode 1.., episodes trained)."""
    train_steps = np.asarray(train_steps, dtype=np.int64)
    train_times = np.asarray(train_times, dtype=np.float64)
    keep = (train_steps >= 1) & (train_steps <= episodes) & np.isfinite(train_times)
    per_episode = np.full(episodes, limit_s)
    per_episode[train_steps[keep] - 1] = np.minimum(train_times[keep], limit_s)
    order = np.argsort(train_steps[keep], kind="stable")
    first_finish = float(train_times[keep][order][0]) if keep.any() else math.nan
    eval_steps = np.asarray(eval_steps, dtype=np.int64)
    done = np.asarray(eval_completed, dtype=np.float64) >= 0.5
    times = np.asarray(eval_times, dtype=np.float64)
    greedy_at: dict[int, float] = {}
    for step, finished, time_s in zip(eval_steps, done, times, strict=False):
        greedy_at[int(step)] = float(time_s) if finished and np.isfinite(time_s) else math.inf
    finishing = sorted(s for s, t in greedy_at.items() if np.isfinite(t))
    return RunCurve(
        episodes=episodes,
        limit_s=limit_s,
        first_greedy_finish=float(finishing[0]) if finishing else math.inf,
        greedy_at=greedy_at,
        training_mean_s=float(per_episode.mean()) if episodes else math.nan,
        first_finish_s=first_finish,
    )


def load_run_curves(uri: str, records: Sequence[RunRecord]) -> dict[str, RunCurve]:
    """The :class:`RunCurve` of every run that logged its training curve, by run id."""
    mlflow_client = tracking.client(uri)

    def history(run_id: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        found = mlflow_client.get_metric_history(run_id, name)
        return (
            np.array([m.step for m in found], dtype=np.int64),
            np.array([m.value for m in found], dtype=np.float64),
        )

    curves: dict[str, RunCurve] = {}
    for record in records:
        try:
            episodes = int(float(record.params.get("training.episodes", "nan")))
            limit = float(record.params.get("training.max_episode_s", "60"))
        except ValueError:
            continue
        full = _artifact_curve(mlflow_client, record.run_id, tracking.TRAIN_SECTION_TIME)
        if full is not None:  # every episode (the logged history is windowed means)
            train_steps = np.flatnonzero(np.isfinite(full)) + 1
            train_times = full[np.isfinite(full)]
        else:
            train_steps, train_times = history(record.run_id, tracking.TRAIN_SECTION_TIME)
        eval_steps, completed = history(record.run_id, "eval/progress_completed")
        time_steps, eval_times = history(record.run_id, "eval/progress_section_time_s")
        if len(completed) == 0:
            continue
        by_step = dict(zip(time_steps.tolist(), eval_times.tolist(), strict=True))
        aligned = np.array([by_step.get(int(s), math.nan) for s in eval_steps])
        curves[record.run_id] = run_curve(
            train_steps, train_times, eval_steps, completed, aligned,
            episodes=episodes, limit_s=limit,
        )  # fmt: skip
    return curves


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, measured: both arms, the difference, its test and a verdict.

    ``difference`` is treatment minus baseline in the metric's unit (lower is what the paper
    claims for the treatment), ``low``/``high`` its 95% percentile-bootstrap interval, ``p``
    the two-sided p-value of ``test``. ``verdict``: ``reproduced`` (the paper's direction,
    p < 0.05), ``contradicted`` (the opposite direction, p < 0.05), ``not reproduced`` (no
    significant difference), or ``not tested: ...`` saying why.
    """

    claim: str
    measure: str
    paper: str
    unit: str
    baseline: str
    treatment: str
    baseline_n: int
    treatment_n: int
    baseline_value: float
    treatment_value: float
    difference: float
    low: float
    high: float
    p: float
    test: str
    verdict: str


def bootstrap_difference(
    treatment: np.ndarray,
    baseline: np.ndarray | float,
    *,
    statistic: str = "mean",
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> tuple[float, float]:
    """95% percentile-bootstrap interval of ``statistic(treatment) - statistic(baseline)``.

    ``baseline`` a number (a fixed reference, e.g. the demonstrator's time) resamples the
    treatment only. A percentile interval stays inside the values the data can give, so it
    never leaves the metric's range (a time or a rate below 0). Seeded: reproducible.
    """
    rng = np.random.default_rng(seed)
    func = np.median if statistic == "median" else np.mean
    t = np.asarray(treatment, dtype=np.float64)
    draws = func(t[rng.integers(0, len(t), (resamples, len(t)))], axis=1)
    if isinstance(baseline, int | float):
        draws = draws - float(baseline)
    else:
        b = np.asarray(baseline, dtype=np.float64)
        draws = draws - func(b[rng.integers(0, len(b), (resamples, len(b)))], axis=1)
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(low), float(high)


def _verdict(difference: float, p: float) -> str:
    if not np.isfinite(p):
        return "not tested: no spread in either arm"
    if p < ALPHA:
        return "reproduced" if difference < 0 else "contradicted"
    return "not reproduced"


def _two_sample_claim(
    claim: str,
    measure: str,
    paper: str,
    unit: str,
    names: tuple[str, str],
    baseline: Sequence[float],
    treatment: Sequence[float],
    *,
    censored: bool = False,
) -> Claim:
    """A claim that the treatment's values are lower than the baseline's.

    Uncensored values (times of finished runs only): Welch's t-test on the means. Censored ones
    (an unfinished run counted as the limit, i.e. ranked last): Mann-Whitney U on the ranks, the
    medians compared.
    """
    from scipy import stats

    b = np.asarray([v for v in baseline if np.isfinite(v)], dtype=np.float64)
    t = np.asarray([v for v in treatment if np.isfinite(v)], dtype=np.float64)
    statistic = "median" if censored else "mean"
    common = dict(claim=claim, measure=measure, paper=paper, unit=unit, baseline=names[0],
                  treatment=names[1], baseline_n=len(b), treatment_n=len(t))  # fmt: skip
    if min(len(b), len(t)) < MIN_RUNS_PER_ARM:
        which = "finished runs" if not censored else "runs"
        return Claim(**common, baseline_value=float(np.mean(b)) if len(b) else math.nan,
                     treatment_value=float(np.mean(t)) if len(t) else math.nan,
                     difference=math.nan, low=math.nan, high=math.nan, p=math.nan, test="-",
                     verdict=f"not tested: fewer than {MIN_RUNS_PER_ARM} {which} in an arm "
                     f"({names[0]} {len(b)}, {names[1]} {len(t)}); one run has no spread "
                     "to test against")  # fmt: skip
    func = np.median if censored else np.mean
    difference = float(func(t) - func(b))
    low, high = bootstrap_difference(t, b, statistic=statistic)
    if censored:
        p = float(stats.mannwhitneyu(t, b, alternative="two-sided").pvalue)
        test = "Mann-Whitney U"
        if np.ptp(np.concatenate([t, b])) == 0:
            p = math.nan
    else:
        p = (float(stats.ttest_ind(t, b, equal_var=False).pvalue)
             if (t.std() > 0 or b.std() > 0) else math.nan)  # fmt: skip
        test = "Welch t"
    return Claim(**common, baseline_value=float(func(b)), treatment_value=float(func(t)),
                 difference=difference, low=low, high=high, p=p, test=test,
                 verdict=_verdict(difference, p))  # fmt: skip


def _versus_reference_claim(
    claim: str, measure: str, paper: str, name: str, values: Sequence[float], reference: float
) -> Claim:
    """A claim that the treatment's times are below a fixed reference (one-sample t-test)."""
    from scipy import stats

    t = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    common = dict(claim=claim, measure=measure, paper=paper, unit="s", baseline="demonstrator",
                  treatment=name, baseline_n=1, treatment_n=len(t), baseline_value=reference)  # fmt: skip
    if len(t) < MIN_RUNS_PER_ARM or not np.isfinite(reference):
        return Claim(**common, treatment_value=float(np.mean(t)) if len(t) else math.nan,
                     difference=math.nan, low=math.nan, high=math.nan, p=math.nan, test="-",
                     verdict=f"not tested: {len(t)} finished {name} run(s), fewer than "
                     f"{MIN_RUNS_PER_ARM}; one run has no spread to test against")  # fmt: skip
    difference = float(t.mean() - reference)
    low, high = bootstrap_difference(t, float(reference))
    p = float(stats.ttest_1samp(t, reference).pvalue) if t.std() > 0 else math.nan
    return Claim(**common, treatment_value=float(t.mean()), difference=difference, low=low,
                 high=high, p=p, test="one-sample t", verdict=_verdict(difference, p))  # fmt: skip


def paper_claims(
    records: Sequence[RunRecord],
    curves: Mapping[str, RunCurve],
    *,
    baseline: str = "human",
    treatment: str = "pbd",
) -> list[Claim]:
    """The paper's claims (Sung & Cho, Section 4 and the abstract), each measured on the runs.

    Training minima are compared with training minima and greedy means with greedy means; the
    paper's 16% sets a final training time (16.032 s) against a minimum (13.545 s).
    """
    arms = {baseline: [r for r in records if r.key("arm") == baseline],
            treatment: [r for r in records if r.key("arm") == treatment]}  # fmt: skip
    names = (baseline, treatment)

    def finished(arm: str, metric: str) -> list[float]:
        return (
            [r.metric(metric) for r in arms[arm] if r.metric(tracking.EVAL_COMPLETED) >= 0.5]
            if metric == tracking.EVAL_SECTION_TIME
            else [r.metric(metric) for r in arms[arm]]
        )

    def curve_values(arm: str, read: Any) -> list[float]:
        return [read(curves[r.run_id]) for r in arms[arm] if r.run_id in curves]

    claims = [
        _two_sample_claim(
            "PbD drives the section faster than human-defined macros",
            "greedy section time after training (finished runs)",
            "16% (16.032 s final vs 13.545 s minimum: mixes the two)",
            "s",
            names,
            finished(baseline, tracking.EVAL_SECTION_TIME),
            finished(treatment, tracking.EVAL_SECTION_TIME),
        ),
        _two_sample_claim(
            "PbD drives the section faster than human-defined macros",
            "fastest training episode (training minimum)",
            "13.545 s PbD minimum; no human-defined minimum given",
            "s",
            names,
            finished(baseline, "train/best_section_time_s"),
            finished(treatment, "train/best_section_time_s"),
        ),
    ]
    demo = [r.metric(tracking.DEMO_SECTION_TIME) for r in arms[treatment]]
    demo_min = [r.metric("demo/section_time_min_s") for r in arms[treatment]]
    demo_mean = float(np.nanmean(demo)) if np.isfinite(demo).any() else math.nan
    demo_fastest = float(np.nanmin(demo_min)) if np.isfinite(demo_min).any() else math.nan
    claims += [
        _versus_reference_claim(
            "PbD drives faster than the human subject (its demonstrator)",
            "greedy section time vs the demonstrator's mean passage",
            "13.545 s minimum vs 15 s (10% faster)",
            treatment,
            finished(treatment, tracking.EVAL_SECTION_TIME),
            demo_mean,
        ),
        _versus_reference_claim(
            "PbD drives faster than the human subject (its demonstrator)",
            "training minimum vs the demonstrator's fastest passage",
            "13.545 s minimum vs 15 s",
            treatment,
            finished(treatment, "train/best_section_time_s"),
            demo_fastest,
        ),
    ]
    if curves:
        claims += _curve_claims(names, curve_values)
    return claims


def _curve_claims(
    names: tuple[str, str], curve_values: Callable[[str, Any], list[float]]
) -> list[Claim]:
    """The claims measured on the runs' curves: convergence and the initial running time."""
    baseline, treatment = names
    claims: list[Claim] = []
    claims.append(_two_sample_claim(
        "PbD converges in fewer episodes",
        "episodes until the greedy policy first finishes (never: counted as episodes + 1)",
        "PbD's time first fell at episode 3,045", "episodes", names,
        curve_values(baseline, lambda c: min(c.first_greedy_finish, c.episodes + 1)),
        curve_values(treatment, lambda c: min(c.first_greedy_finish, c.episodes + 1)),
        censored=True,
    ))  # fmt: skip
    claims.append(_two_sample_claim(
        "PbD converges in fewer episodes",
        "area under the training curve / episodes (unfinished = the episode limit)",
        "Fig. 5 (no figure given)", "s", names,
        curve_values(baseline, lambda c: c.training_mean_s),
        curve_values(treatment, lambda c: c.training_mean_s), censored=True,
    ))  # fmt: skip
    for episodes in CLAIM_EPISODES:

        def at(c: RunCurve, n: int = episodes) -> float:
            return min(c.greedy_at.get(n, math.nan), c.limit_s)  # unfinished: the limit

        b, t = curve_values(baseline, at), curve_values(treatment, at)
        if not np.isfinite(b + t).any():
            continue  # not evaluated at this episode count
        claims.append(_two_sample_claim(
            "PbD converges in fewer episodes",
            f"greedy section time after {episodes:,} episodes (unfinished: the episode limit)",
            "Fig. 5 (no figure given)", "s", names, b, t, censored=True,
        ))  # fmt: skip
    claims.append(_two_sample_claim(
        "PbD's initial running time is faster",
        "time of the first training episode that finished",
        "Fig. 5 (no figure given)", "s", names,
        curve_values(baseline, lambda c: c.first_finish_s),
        curve_values(treatment, lambda c: c.first_finish_s),
    ))  # fmt: skip
    return claims


def _number(value: float, unit: str) -> str:
    if value == math.inf or value >= 1e9:
        return "never"
    if not np.isfinite(value):
        return "-"
    return f"{value:,.0f}" if unit == "episodes" else f"{value:.3f}"


def format_claims(claims: Sequence[Claim]) -> str:
    """The claims as text: one block per claim, the measured values, interval, test, verdict."""
    if not claims:
        return ""
    lines = ["The paper's claims, measured (lower is the paper's direction for PbD; 95% bootstrap "
             f"interval of the difference; verdict at p < {ALPHA:g}):"]  # fmt: skip
    for c in claims:
        stat = "median" if c.test == "Mann-Whitney U" else "mean"
        head = (f"- {c.claim}: {c.measure}. {c.baseline} {stat} {_number(c.baseline_value, c.unit)}"
                f" (n={c.baseline_n}), {c.treatment} {_number(c.treatment_value, c.unit)} "
                f"(n={c.treatment_n})")  # fmt: skip
        if np.isfinite(c.difference) and np.isfinite(c.p):
            head += (f"; difference {c.difference:+.3f} {c.unit} [{c.low:+.3f}, {c.high:+.3f}], "
                     f"{c.test} p = {_p(c.p)}")  # fmt: skip
        lines.append(f"{head} -> {c.verdict.upper() if not c.verdict.startswith('not tested') else c.verdict}"
                     f"  [paper: {c.paper}]")  # fmt: skip
    return "\n".join(lines)
