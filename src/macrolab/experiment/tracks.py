"""``experiment=tracks``: the comparison on several tracks, one table per track and a summary.

The multirun sweeps ``simulator.track`` with both arms and several seeds
(``conf/experiment/tracks.yaml``); :class:`TracksCallback` then prints, per track, the usual
report table (:func:`macrolab.experiment.report.format_report`) and a summary across tracks:
per track the runs and finished runs of each arm, their mean section times, and PbD against
human-defined (improvement and Welch p) only where both arms have at least 2 finished runs;
otherwise the line says why there is no test. Written to ``report_tracks.txt`` in the sweep
folder.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from macrolab.experiment.callbacks import TrackingCallback
from macrolab.experiment.interrupts import resolved_node
from macrolab.experiment.report import RunRecord, build_report, format_report

log = logging.getLogger(__name__)

#: The run parameter that names a run's track (the flattened ``simulator.track``).
TRACK_PARAM = "params.simulator.track"
MIN_FINISHED = 2


def split_by_track(records: Sequence[RunRecord]) -> dict[str, list[RunRecord]]:
    """The runs of each track, tracks in order of first appearance."""
    out: dict[str, list[RunRecord]] = {}
    for record in records:
        out.setdefault(record.key(TRACK_PARAM), []).append(record)
    return out


def summary_line(track: str, records: Sequence[RunRecord]) -> dict[str, Any]:
    """One track's row of the summary: runs, finished runs and mean times per arm, the test."""
    built = build_report(records, group_by=("arm",))
    groups = {g.group: g for g in built.groups}
    row: dict[str, Any] = {"track": track}
    for arm in ("human", "pbd"):
        g = groups.get(arm)
        row[f"{arm}_runs"] = g.runs if g else 0
        row[f"{arm}_finished"] = len(g.section_times) if g else 0
        row[f"{arm}_mean_s"] = float(np.mean(g.section_times)) if g and g.section_times else None
    c = built.comparison
    if c is None:
        row["improvement_pct"] = row["welch_p"] = None
        row["note"] = f"no test: needs >= {MIN_FINISHED} finished runs an arm"
    else:
        row["improvement_pct"] = c.improvement_pct
        row["welch_p"] = c.welch_p
        faster = "PbD faster" if c.improvement_pct > 0 else "PbD NOT faster"
        row["note"] = f"{faster}, {'significant' if c.significant else 'not significant'} at 0.05"
    return row


def tracks_report_text(records: Sequence[RunRecord], experiment: str = "tracks") -> str:
    """Every track's table, then the summary across tracks (see the module docstring)."""
    by_track = split_by_track(records)
    parts = []
    for track, members in by_track.items():
        parts.append(format_report(build_report(members, experiment=f"{experiment}: {track}")))
    rows = [summary_line(track, members) for track, members in by_track.items()]

    def mean(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f}"

    width = max([10] + [len(r["track"]) + 1 for r in rows])
    header = (
        f"{'track':<{width}}{'human fin/runs':>15}{'human s':>9}{'pbd fin/runs':>14}{'pbd s':>9}"
        f"{'pbd vs human':>14}{'Welch p':>9}  note"
    )
    lines = [f"macrolab tracks summary: {experiment}", header, "-" * len(header)]
    for r in rows:
        improvement = "-" if r["improvement_pct"] is None else f"{r['improvement_pct']:+.1f}%"
        p = "-" if r["welch_p"] is None else f"{r['welch_p']:.2g}"
        lines.append(
            f"{r['track']:<{width}}{r['human_finished']:>9}/{r['human_runs']:<5}"
            f"{mean(r['human_mean_s']):>9}{r['pbd_finished']:>8}/{r['pbd_runs']:<5}"
            f"{mean(r['pbd_mean_s']):>9}{improvement:>14}{p:>9}  {r['note']}"
        )
    tested = [r for r in rows if r["improvement_pct"] is not None]
    faster = sum(r["improvement_pct"] > 0 for r in tested)
    lines.append(
        f"tested on {len(tested)} of {len(rows)} tracks; PbD faster on {faster} of them"
        + (
            f"; mean improvement {np.mean([r['improvement_pct'] for r in tested]):+.1f}%"
            if tested
            else ""
        )
    )
    return "\n\n".join(parts + ["\n".join(lines)])


class TracksCallback(TrackingCallback):
    """The multirun callback of ``experiment=tracks``: MLflow as usual, then the per-track report."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        tracking = resolved_node(config, "tracking")
        if not self.report or not tracking or not tracking.get("enabled", True):
            return
        from macrolab.experiment import report as reporting
        from macrolab.files import atomic_write_text

        sweep_dir = str(resolved_node(config, "hydra.sweep.dir"))
        records = reporting.load_runs(tracking["uri"], tracking["experiment"], multirun=sweep_dir)
        if not records:
            print(f"macrolab report: no finished runs recorded for {sweep_dir}", flush=True)
            return
        text = tracks_report_text(records, tracking["experiment"])
        print("\n" + text, flush=True)
        out = Path(sweep_dir) / "report_tracks.txt"
        atomic_write_text(out, text + "\n")
        print(f"(report written to {out}; MLflow: {tracking['uri']})", flush=True)
