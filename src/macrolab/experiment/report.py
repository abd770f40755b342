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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.experiment import tracking

#: The paper's figures (Sung & Cho, Section 4): evaluation section time after 8,000 episodes.
PAPER_HUMAN_DEFINED_S = 16.032
PAPER_PBD_S = 13.545
PAPER_DEMONSTRATOR_S = 15.0
PAPER_IMPROVEMENT_PCT = 100.0 * (PAPER_HUMAN_DEFINED_S - PAPER_PBD_S) / PAPER_HUMAN_DEFINED_S
PAPER_VS_DEMONSTRATOR_PCT = 100.0 * (PAPER_DEMONSTRATOR_S - PAPER_PBD_S) / PAPER_DEMONSTRATOR_S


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
    """Runs of ``experiment`` (optionally only one multirun's), oldest first."""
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
    return records


def latest_multirun(uri: str, experiment: str) -> str | None:
    """The ``multirun`` tag of the most recently started finished run, if any."""
    mlflow_client = tracking.client(uri)
    found = mlflow_client.get_experiment_by_name(experiment)
    if found is None:
        return None
    runs = mlflow_client.search_runs(
        [found.experiment_id],
        filter_string="attributes.status = 'FINISHED'",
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
    def of(cls, values: Iterable[float]) -> Interval:
        """The interval over the finite values (NaN fields when there are none)."""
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
        return cls(n, mean, mean - half, mean + half, std)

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
class Report:
    """Everything the table prints."""

    experiment: str
    group_by: tuple[str, ...]
    groups: tuple[GroupSummary, ...]
    comparison: Comparison | None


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
    if len(a) < 2 or len(b) < 2:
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
    return Report(experiment, tuple(group_by), tuple(groups), comparison)


def _mean_text(interval: Interval | None) -> str:
    if interval is None or interval.n == 0:
        return "-"
    return f"{interval.mean:.3f}"


def _p(value: float) -> str:
    if not np.isfinite(value):
        return "-"
    return f"{value:.2g}" if value >= 1e-4 else f"{value:.1e}"


def _demonstrator_text(group: GroupSummary) -> str:
    if not np.isfinite(group.demonstrator_section_time_s):
        return "-"
    pct = group.vs_demonstrator_pct
    relation = (
        "" if not np.isfinite(pct) else f" {abs(pct):.1f}% {'shorter' if pct >= 0 else 'longer'}"
    )
    return f"{group.demonstrator_section_time_s:.3f}{relation}"


def _versus_demonstrator_line(group: str, pct: float, p: float, test: str) -> str:
    relation = f"{pct:.1f}% shorter" if pct >= 0 else f"{-pct:.1f}% longer"
    return f"{group} vs demonstrator: {relation} than the demonstrator's own time ({test} t-test p = {_p(p)})"


def format_report(report: Report) -> str:
    """The table as text (fixed-width, one screen)."""
    group_label = "/".join(name.rsplit(".", 1)[-1] for name in report.group_by)
    width = max([14, len(group_label) + 1] + [len(g.group) + 1 for g in report.groups])
    demo = [g.demonstrator_section_time_s for g in report.groups]
    demo = [d for d in demo if np.isfinite(d)]
    per_group_demo = len({round(d, 6) for d in demo}) > 1
    header = (
        f"{group_label:<{width}}{'runs':>5}  {'eval section time s [95% CI]':<28}"
        f"{'completed':>10}  {'lateral dev m':<22}{'zigzag /s':<20}{'best train s':<26}"
        f"{'macros allow s':<16}"
    )
    if per_group_demo:
        header += "demonstrator s, agent vs it"
    lines = [f"macrolab report: {report.experiment}", header, "-" * len(header)]
    for g in report.groups:
        lines.append(
            f"{g.group:<{width}}{g.runs:>5}  {g.section_time_s.text():<28}{g.completion_rate:>10.0%}  "
            f"{g.lateral_dev_m.text(2):<22}{g.zigzag_per_s.text(2):<20}"
            f"{g.best_train_section_time_s.text(3):<26}"
            f"{_mean_text(g.library_best_s):<16}"
            + (_demonstrator_text(g) if per_group_demo else "")
        )
    if demo and not per_group_demo:
        lines.append(
            f"{'demonstrator':<{width}}{'':>5}  {np.mean(demo):<28.3f}  (the scripted driver's own mean time on the section)"
        )
    c = report.comparison
    lines.append("")
    if c is not None:
        verdict = "significant" if c.significant else "NOT significant"
        lines.append(
            f"{c.treatment} vs {c.baseline}: {c.improvement_pct:.1f}% "
            f"{'shorter' if c.improvement_pct >= 0 else 'LONGER'} section time "
            f"(Welch t = {c.welch_t:.2f}, p = {_p(c.welch_p)}; Mann-Whitney U = "
            f"{c.mannwhitney_u:.0f}, p = {_p(c.mannwhitney_p)}): {verdict} at 0.05"
        )
        if np.isfinite(c.vs_demonstrator_pct):
            lines.append(
                _versus_demonstrator_line(
                    c.treatment, c.vs_demonstrator_pct, c.vs_demonstrator_p, c.vs_demonstrator_test
                )
            )
    elif {"human", "pbd"} & {g.group for g in report.groups}:
        finished = {g.group: len(g.section_times) for g in report.groups}
        lines.append(
            "comparison: not made: it needs both arms (human, pbd) with >= 2 finished runs each "
            f"(finished: human {finished.get('human', 0)}, pbd {finished.get('pbd', 0)}); no "
            "improvement or p-value is given from fewer"
        )
        pbd = next((g for g in report.groups if g.group == "pbd"), None)
        if pbd is not None and len(pbd.section_times) >= 2 and np.isfinite(pbd.vs_demonstrator_pct):
            lines.append(_versus_demonstrator_line(pbd.group, *versus_demonstrator(pbd)))
    lines.append(
        "(best train s: the fastest training episode, the paper's 'minimum'; macros allow s: the "
        "fastest finish a beam and a cell search over macro sequences find, i.e. what the library "
        "permits)"
    )
    lines.append(
        f"paper (Sung & Cho): human-defined {PAPER_HUMAN_DEFINED_S:.3f} s, PbD {PAPER_PBD_S:.3f} s "
        f"({PAPER_IMPROVEMENT_PCT:.1f}% shorter), human subject {PAPER_DEMONSTRATOR_S:.0f} s "
        f"(PbD {PAPER_VS_DEMONSTRATOR_PCT:.1f}% shorter); one run each, no test"
    )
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
