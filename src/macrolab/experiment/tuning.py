"""The equal tuning budget: one protocol, applied the same way to both arms.

The protocol (docs/experiment.md, "Equal tuning budget"), fixed before any trial ran:

1. ``macrolab experiment=paper sweep=tune``: one plain Hydra grid of trial x arm x seed. Every
   trial (``conf/tune/<name>.yaml``) changes ONE factor of the base setting (a one-factor-at-a-
   time design, not a factorial one: interactions are not measured); both arms run the same
   trials on the tuning seeds 0-4 only.
2. The objective of a trial on an arm, :func:`objective`: the mean over its seeds of the greedy
   section time after training, an unfinished run counted as the episode limit (60 s). Lower is
   better; it ranks "finishes slowly" above "does not finish".
3. Each arm's own setting: per factor, the level with the lowest objective on that arm (the
   base level on a tie); the chosen levels together.
   The shared setting: per factor, the level with the lowest mean over the two arms of the
   objective relative to the arm's base trial. The library factor is arm-specific in content
   (the human-defined library's wheel reading; PbD's Diff units) but is chosen the same way.
4. Both settings, and the base setting, are reported on seeds no choice saw (10-29).

``python -m macrolab.experiment.tuning [--uri URI] [--experiment tune]`` prints the objective of
every trial on both arms, the picks, and the ``conf/tune`` defaults lists that compose them.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from macrolab.experiment import tracking
from macrolab.experiment.report import RunRecord, load_runs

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
        out.append(TrialScore(trial, factor, level, arm, value, len(members), finished, seeds))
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
    """The trials, both arms side by side, then the picks and their conf/tune defaults lists."""
    arms = sorted({s.arm for s in table}, key=lambda a: {"human": 0, "pbd": 1}.get(a, 2))
    by = {(s.arm, s.trial): s for s in table}
    trials = list(dict.fromkeys(s.trial for s in table))
    trials.sort(key=lambda t: (t != BASE, t))
    header = f"{'trial':<24}" + "".join(f"{arm + ' objective s (finished)':<34}" for arm in arms)
    lines = [header, "-" * len(header)]
    for trial in trials:
        row = f"{trial:<24}"
        for arm in arms:
            s = by.get((arm, trial))
            row += (
                f"{s.objective_s:<8.3f}({s.finished}/{s.runs}, seeds {min(s.seeds)}-{max(s.seeds)})"
                if s and s.seeds
                else "-"
            ).ljust(34)
        lines.append(row)
    lines.append("")
    for who, factors in chosen.items():
        changed = [t for t in factors.values() if t != BASE]
        lines.append(f"{who}: " + (", ".join(changed) if changed else "the base setting"))
        lines.append(
            "  conf/tune defaults: [" + ", ".join(changed) + "]" if changed else "  (no change)"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Print the tuning table of an experiment's runs (see the module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uri", default="sqlite:///outputs/mlflow.db")
    parser.add_argument("--experiment", default="tune")
    args = parser.parse_args(argv)
    uri = args.uri
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        from pathlib import Path

        uri = tracking.sqlite_uri(Path(uri[len("sqlite:///") :]).resolve())
    table = scores(load_runs(uri, args.experiment))
    arms = sorted({s.arm for s in table})
    print(format_tuning(table, picks(table, arms)))


if __name__ == "__main__":
    main()
