"""The equal tuning budget: one protocol, applied the same way to both arms.

The protocol (docs/experiment.md, "Equal tuning budget"), fixed before any trial ran:

1. ``macrolab experiment=paper_untuned sweep=tune``: one plain Hydra grid of trial x arm x
   seed. Every trial (``conf/tune/<name>.yaml``) changes ONE factor of the base setting (a one-
   factor-at-a-time design, not a factorial one: interactions are not measured); both arms run
   the same trials on tuning seeds only (0-2 here; the protocol allows 0-4).
2. The objective of a trial on an arm, :func:`objective`: the mean over its seeds of the greedy
   section time after training, an unfinished run counted as the episode limit (60 s). Lower is
   better; it ranks "finishes slowly" above "does not finish".
3. Each arm's own setting: per factor, the level with the lowest objective on that arm (the
   base level on a tie); the chosen levels together.
   The shared setting: per factor, the level with the lowest mean over the two arms of the
   objective relative to the arm's base trial. The library factor is arm-specific in content
   (the human-defined library's wheel reading; PbD's Diff units) but is chosen the same way.
4. Both settings, and the base setting, are reported on seeds no choice saw (10-19, 10-29).
   ``experiment=paper`` is ``experiment=paper_untuned`` with the shared setting
   (``conf/tune/shared.yaml``); each arm's own is ``conf/tune/own_<arm>.yaml``.

Commands (``python -m macrolab.experiment.tuning ...``): ``run --trials a,b --seeds 0-2 --out
rows.jsonl [experiment=paper_untuned ...]`` measures every (trial, arm, seed) as the main job would,
without its tracking (:func:`run_one`; the Hydra grid ``sweep=tune`` runs the same jobs through
MLflow); ``table rows.jsonl`` (or ``--uri``) prints the objective of every trial on both arms and
the picks; ``claims rows.jsonl`` prints the report and the paper's claims per trial.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from macrolab.experiment import tracking
from macrolab.experiment.report import RunRecord, load_runs
from macrolab.files import fingerprint

#: The description of a trial reads "tune <factor>=<level>" ("tune baseline" for the base).
TRIAL_PREFIX = "tune "
BASE = "baseline"


@dataclass(frozen=True)
class TrialScore:
    """One trial on one arm: its objective and how many of its runs finished."""

    trial: str
    factor: str
    level: str
    arm: str
    objective_s: float
    runs: int
    finished: int
    seeds: tuple[int, ...]
    #: The mean greedy section time over the finished runs only (NaN: none finished).
    finished_mean_s: float = math.nan


def trial_of(description: str) -> tuple[str, str]:
    """(factor, level) of a trial's description; ("baseline", "base") for the base trial."""
    body = description[len(TRIAL_PREFIX) :] if description.startswith(TRIAL_PREFIX) else ""
    if body == BASE or "=" not in body:
        return BASE, "base"
    factor, _, level = body.partition("=")
    return factor, level


def objective(records: Sequence[RunRecord]) -> tuple[float, int]:
    """(mean greedy section time, an unfinished run counted as its episode limit; finished runs)."""
    values, finished = [], 0
    for record in records:
        limit = float(record.params.get("training.max_episode_s", "60"))
        done = record.metric(tracking.EVAL_COMPLETED) >= 0.5
        time_s = record.metric(tracking.EVAL_SECTION_TIME)
        finished += int(done and math.isfinite(time_s))
        values.append(time_s if done and math.isfinite(time_s) else limit)
    return (float(np.mean(values)) if values else math.nan), finished


def _finished_mean(records: Sequence[RunRecord]) -> float:
    times = [r.metric(tracking.EVAL_SECTION_TIME) for r in records
             if r.metric(tracking.EVAL_COMPLETED) >= 0.5]  # fmt: skip
    times = [t for t in times if math.isfinite(t)]
    return float(np.mean(times)) if times else math.nan


def scores(records: Sequence[RunRecord]) -> list[TrialScore]:
    """The objective of every (trial, arm) among ``records``."""
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for record in records:
        description = record.params.get("description", "")
        if not description.startswith(TRIAL_PREFIX):
            continue
        groups.setdefault((description, record.key("arm")), []).append(record)
    out = []
    for (description, arm), members in sorted(groups.items()):
        factor, level = trial_of(description)
        value, finished = objective(members)
        seeds = tuple(sorted(int(r.key("seed")) for r in members if r.key("seed").isdigit()))
        trial = description[len(TRIAL_PREFIX) :]
        out.append(TrialScore(trial, factor, level, arm, value, len(members), finished, seeds,
                              _finished_mean(members)))  # fmt: skip
    return out


def picks(table: Sequence[TrialScore], arms: Sequence[str]) -> dict[str, dict[str, str]]:
    """Per arm and ``shared``: factor -> the chosen trial (the base level: ``baseline``).

    Rule 3 of the module doc: lowest objective per factor; shared: lowest mean relative
    objective over the arms; the base level wins ties.
    """
    by = {(s.arm, s.trial): s for s in table}
    base = {arm: by.get((arm, BASE)) for arm in arms}
    factors: dict[str, list[str]] = {}
    for s in table:
        if s.factor != BASE and s.trial not in factors.setdefault(s.factor, []):
            factors[s.factor].append(s.trial)
    chosen: dict[str, dict[str, str]] = {arm: {} for arm in (*arms, "shared")}
    for factor, trials in factors.items():
        for arm in arms:
            best, best_value = BASE, base[arm].objective_s if base[arm] else math.inf
            for trial in trials:
                score = by.get((arm, trial))
                if score is not None and score.objective_s < best_value:
                    best, best_value = trial, score.objective_s
            chosen[arm][factor] = best
        relative = {BASE: 1.0}
        for trial in trials:
            ratios = [
                by[(arm, trial)].objective_s / base[arm].objective_s
                for arm in arms
                if (arm, trial) in by and base[arm]
            ]
            relative[trial] = float(np.mean(ratios)) if len(ratios) == len(arms) else math.inf
        chosen["shared"][factor] = min(relative, key=lambda t: (relative[t], t != BASE))
    return chosen


def format_tuning(table: Sequence[TrialScore], chosen: Mapping[str, Mapping[str, str]]) -> str:
    """The trials, both arms side by side, then the picks (the trials whose levels are chosen)."""
    arms = sorted({s.arm for s in table}, key=lambda a: {"human": 0, "pbd": 1}.get(a, 2))
    by = {(s.arm, s.trial): s for s in table}
    trials = list(dict.fromkeys(s.trial for s in table))
    trials.sort(key=lambda t: (t != BASE, t))
    header = f"{'trial':<24}" + "".join(
        f"{arm + ': objective s, finished mean s (n/runs)':<46}" for arm in arms
    )
    lines = [header, "-" * len(header)]
    for trial in trials:
        row = f"{trial:<24}"
        for arm in arms:
            s = by.get((arm, trial))
            mean = f"{s.finished_mean_s:.3f}" if s and math.isfinite(s.finished_mean_s) else "-"
            row += (
                f"{s.objective_s:<8.3f}{mean:<8}({s.finished}/{s.runs}, seeds "
                f"{min(s.seeds)}-{max(s.seeds)})"
                if s and s.seeds
                else "-"
            ).ljust(46)
        lines.append(row)
    lines.append("")
    for who, factors in chosen.items():
        changed = [t for t in factors.values() if t != BASE]
        lines.append(f"{who}: " + (", ".join(changed) if changed else "the base setting"))
    return "\n".join(lines)


# -- running the trials without the tracking overhead ----------------------------------------
def job_settings(overrides: Sequence[str]) -> dict:
    """The settings one ``macrolab`` job would get from ``overrides`` (composed as by the app).

    Paths resolve against ``$MACROLAB_ROOT`` (else the working directory), as in a job.
    """
    import os

    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    os.environ.setdefault("MACROLAB_ROOT", os.getcwd())
    GlobalHydra.instance().clear()
    with initialize_config_module("macrolab.conf", version_base=None):
        cfg = compose("config", overrides=list(overrides))
    OmegaConf.set_struct(cfg, False)
    cfg.pop("hydra", None)
    cfg.paths.root_dir = os.environ["MACROLAB_ROOT"]
    cfg.paths.output_dir = None  # a job's own folder: Hydra's; nothing is written here
    return OmegaConf.to_container(cfg, resolve=True)


#: Per process: simulators, demonstrations and libraries already built, by config hash.
_LIBRARIES: dict[str, Any] = {}


def run_one(overrides: Sequence[str]) -> dict:
    """One job's measurement, as the main job computes it, without MLflow, figures or files.

    The same composed config, demonstration (the shared cache), library and seeded training as
    ``macrolab <overrides>``, so the same section times; the per-episode metrics are reduced
    to what the tuning objective and the claims need (:class:`~macrolab.experiment.report.RunCurve`).
    """
    from pathlib import Path

    from macrolab.execution.training import train
    from macrolab.experiment import pipeline
    from macrolab.experiment.report import run_curve

    settings = job_settings(overrides)
    simulator_key = fingerprint(settings["simulator"])
    env = pipeline.checked_settings(settings, env=_LIBRARIES.get(simulator_key))
    _LIBRARIES[simulator_key] = env
    demo_key = "demo" + pipeline.demonstration_key(settings) + simulator_key
    if demo_key not in _LIBRARIES:  # the cached demonstration, read once per process
        cache = Path(settings["paths"]["cache_dir"])
        collected = pipeline.demonstrations(settings, cache, progress=False)
        reference = pipeline.section_reference(collected, env, zigzag_deadband=0.05)
        _LIBRARIES[demo_key] = (collected, reference)
    collected, reference = _LIBRARIES[demo_key]
    key = fingerprint(settings["macros"], settings["distance"], settings["selector"],
                               pipeline.demonstration_key(settings))  # fmt: skip
    if key not in _LIBRARIES:
        _LIBRARIES[key] = pipeline.macro_library(settings, collected)[0]
    training = dict(settings["training"], progress=False)
    result = train(simulator=env, discretiser=settings["discretiser"], reward=settings["reward"],
                   learner=settings["learner"], training=training, library=_LIBRARIES[key],
                   seed=int(settings["seed"]))  # fmt: skip
    times = np.asarray(result.curves.section_time_s, dtype=np.float64)
    done = np.asarray(result.curves.finished, dtype=bool) & np.isfinite(times)
    steps = np.flatnonzero(done) + 1
    evaluations = [e for e in result.evaluations]
    curve = run_curve(steps, times[done], np.array([e.episode for e in evaluations]),
                      np.array([float(e.completed) for e in evaluations]),
                      np.array([e.section_time_s for e in evaluations]),
                      episodes=len(times), limit_s=float(training["max_episode_s"]))  # fmt: skip
    final = result.final
    return {
        "overrides": list(overrides),
        "description": settings["description"],
        "arm": settings["arm"],
        "seed": int(settings["seed"]),
        "episodes": len(times),
        "max_episode_s": float(training["max_episode_s"]),
        "completed": bool(final.completed),
        "section_time_s": float(final.section_time_s) if final.completed else None,
        "best_train_s": float(times[done].min()) if done.any() else None,
        "completion_rate": float(done.mean()) if len(done) else None,
        "lateral_dev_m": pipeline.lateral_deviation_m(final.path, reference),
        "zigzag_per_s": pipeline.zigzag_per_s(final.path.get("steer", np.zeros(0)),
                                              final.path.get("time_s", np.zeros(0)), 0.05),
        "demo_s": float(np.mean(reference.times_s)),
        "demo_min_s": float(np.min(reference.times_s)),
        "curve": {"first_greedy_finish": curve.first_greedy_finish if np.isfinite(
            curve.first_greedy_finish) else None,
            "greedy_at": {str(k): (v if np.isfinite(v) else None) for k, v in curve.greedy_at.items()},
            "training_mean_s": curve.training_mean_s, "first_finish_s": curve.first_finish_s
            if np.isfinite(curve.first_finish_s) else None},
    }  # fmt: skip


def records_of(rows: Sequence[Mapping]) -> tuple[list[RunRecord], dict]:
    """RunRecords (and their RunCurves by run id) of :func:`run_one` rows, for the report."""
    from macrolab.experiment.report import RunCurve

    records, curves = [], {}
    for i, row in enumerate(rows):
        run_id = f"row{i}"
        metrics = {tracking.EVAL_COMPLETED: float(row["completed"]),
                   tracking.DEMO_SECTION_TIME: row["demo_s"],
                   "demo/section_time_min_s": row["demo_min_s"],
                   "train/best_section_time_s": row["best_train_s"] if row["best_train_s"]
                   is not None else math.nan}  # fmt: skip
        if row["section_time_s"] is not None:
            metrics[tracking.EVAL_SECTION_TIME] = row["section_time_s"]
        for name, key in ((tracking.EVAL_LATERAL_DEV, "lateral_dev_m"),
                          (tracking.EVAL_ZIGZAG, "zigzag_per_s")):  # fmt: skip
            if row.get(key) is not None:
                metrics[name] = row[key]
        records.append(RunRecord(run_id, "", "FINISHED", {"arm": row["arm"], "seed": str(row["seed"])},
                                 {"description": row["description"],
                                  "training.episodes": str(row["episodes"]),
                                  "training.max_episode_s": str(row["max_episode_s"])}, metrics))  # fmt: skip
        c = row["curve"]
        curves[run_id] = RunCurve(
            episodes=row["episodes"], limit_s=row["max_episode_s"],
            first_greedy_finish=c["first_greedy_finish"] if c["first_greedy_finish"] is not None
            else math.inf,
            greedy_at={int(k): (v if v is not None else math.inf) for k, v in c["greedy_at"].items()},
            training_mean_s=c["training_mean_s"],
            first_finish_s=c["first_finish_s"] if c["first_finish_s"] is not None else math.nan,
        )  # fmt: skip
    return records, curves


def _seeds(text: str) -> list[int]:
    low, _, high = text.partition("-")
    return list(range(int(low), int(high or low) + 1))


def run(args: argparse.Namespace) -> None:
    """Run every (trial, arm, seed) not yet in ``args.out``, ``args.jobs`` at a time."""
    import json
    from pathlib import Path

    from joblib import Parallel, delayed

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = set()
    if out.exists():
        done = {tuple(json.loads(line)["overrides"]) for line in out.read_text().splitlines()}
    jobs = []
    for seed in _seeds(args.seeds):  # seeds slowest: a cut-short run keeps arms and trials even
        for trial in args.trials.split(","):
            for arm in args.arms.split(","):
                overrides = (*args.base, f"+tune={trial}", f"macros={arm}", f"seed={seed}")
                if overrides not in done:
                    jobs.append(overrides)
    print(f"{len(jobs)} jobs to run into {out}", flush=True)
    with out.open("a") as handle:
        for row in Parallel(n_jobs=args.jobs, return_as="generator")(
            delayed(run_one)(job) for job in jobs
        ):
            handle.write(json.dumps(row) + "\n")
            handle.flush()
            time_s = row["section_time_s"]
            print(f"{row['description']:<32} {row['arm']:<6} seed {row['seed']:>2}: "
                  f"{'DNF' if time_s is None else f'{time_s:.3f} s'}", flush=True)  # fmt: skip


def _load_rows(paths: Sequence[str]) -> list[dict]:
    import json
    from pathlib import Path

    return [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line]


def main(argv: Sequence[str] | None = None) -> None:
    """``run`` the trials, or print the tuning table / the claims of their rows or MLflow runs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_p = sub.add_parser("run", help="run (trial, arm, seed) jobs into a JSON-lines file")
    run_p.add_argument("--trials", default="baseline")
    run_p.add_argument("--arms", default="human_table1,pbd")
    run_p.add_argument("--seeds", default="0-2", help="first-last, e.g. 10-29")
    run_p.add_argument("--out", required=True)
    run_p.add_argument("--jobs", type=int, default=2)
    run_p.add_argument("base", nargs="*", default=["experiment=paper_untuned"])
    table_p = sub.add_parser("table", help="the tuning table and the picks")
    claims_p = sub.add_parser("claims", help="the paper's claims per trial (description)")
    for sub_parser in (table_p, claims_p):
        sub_parser.add_argument("rows", nargs="*", help="JSON-lines files written by run")
        sub_parser.add_argument("--uri", help="or read MLflow runs from this store")
        sub_parser.add_argument("--experiment", default="tune")
        sub_parser.add_argument("--only", default="", help="rows whose description has this")
    claims_p.add_argument("--merge", action="store_true",
                          help="one comparison of every selected row (e.g. each arm's own setting)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args)
        return
    if args.uri:
        uri = args.uri
        if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
            from pathlib import Path

            uri = tracking.sqlite_uri(Path(uri[len("sqlite:///") :]).resolve())
        records, curves = load_runs(uri, args.experiment), None
    else:
        records, curves = records_of(_load_rows(args.rows))
    records = [r for r in records if args.only in r.params.get("description", "")]
    if args.command == "table":
        table = scores(records)
        print(format_tuning(table, picks(table, sorted({s.arm for s in table}))))
        return
    from macrolab.experiment.report import build_report, format_claims, format_report, paper_claims

    groups = (
        {f"merged: {args.only or 'every row'}": records}
        if args.merge
        else {d: [r for r in records if r.params.get("description", "") == d]
              for d in dict.fromkeys(r.params.get("description", "") for r in records)}
    )  # fmt: skip
    for description, members in groups.items():
        print(format_report(build_report(members, experiment=description)).split("\n(best")[0])
        print(format_claims(paper_claims(members, {r.run_id: curves[r.run_id] for r in members}
                                         if curves else {})))  # fmt: skip
        print()


if __name__ == "__main__":
    main()
