"""Where users wait: app start-up, and the main job end to end, each with the load average.

    .venv/bin/python benchmarks/bench_main.py                  # start-up of every app (~1 min)
    .venv/bin/python benchmarks/bench_main.py --main-job       # + the main job, cold and warm
    .venv/bin/python benchmarks/bench_main.py --main-job --n-jobs 1 2   # + 1 worker against 2

1. Start-up: ``<app> --help`` wall time (best of 3, so warm: files cached, numba not involved)
   and ``python -X importtime -c "import macrolab.apps.<app>"`` (the import alone), per app,
   and whether the command imported mlflow, matplotlib, highway-env, pymunk or scikit-learn.
2. ``--main-job``: ``macrolab`` (both arms x 5 seeds x 8,000 episodes, 2 workers) in a fresh
   folder: *cold* with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new folder, so the
   numba cache of this checkout is left alone) and nothing under ``outputs/``; *warm* in another
   fresh folder with that numba cache filled; *warm, outputs cached* again in the warm run's
   folder (demonstration, Fig. 4 and library searches cached). Per run: the wall time, the
   seconds per job (from each job's ``result.json``), and MLflow's time per job
   (``time/mlflow_s``, read from the SQLite store with plain sqlite3). ``--n-jobs 1 2``: warm
   runs with ``hydra.launcher.n_jobs`` 1 and 2, back to back, as a ratio.

The machine may be shared: every figure is printed with ``os.getloadavg()`` at its start, and
comparisons are same-run ratios. The MLflow template store (``~/.cache/macrolab``) is made once
per machine, so it is warm in every run here except on a new machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
APPS = {
    "macrolab": "main",
    "macrolab-generate": "generate",
    "macrolab-train": "train",
    "macrolab-record": "record",
    "macrolab-report": "report",
    "macrolab-components": "components",
}
HEAVY = ("mlflow", "matplotlib", "highway_env", "pymunk", "sklearn", "numba", "gymnasium")


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def startup() -> None:
    print(f"1. start-up ({load()}; target: macrolab --help and macrolab-generate --help < 1 s)")
    print("   app                    --help   import   heavy modules imported by --help")
    for app, module in APPS.items():
        times = []
        for _ in range(3):
            began = time.perf_counter()
            subprocess.run([str(BIN / app), "--help"], capture_output=True, check=True)
            times.append(time.perf_counter() - began)
        done = subprocess.run(
            [sys.executable, "-X", "importtime", "-c", f"import macrolab.apps.{module}"],
            capture_output=True,
            text=True,
            check=True,
        )
        import_us = int(done.stderr.strip().splitlines()[-1].split("|")[1])
        probe = (
            "import runpy, sys; sys.argv = ['x', '--help']\n"
            f"try: runpy.run_module('macrolab.apps.{module}', run_name='__main__')\n"
            "except SystemExit: pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)"
        )
        heavy = (
            subprocess.run(
                [sys.executable, "-c", probe], capture_output=True, text=True, check=True
            )
            .stderr.strip()
            .splitlines()[-1:]
        )
        print(
            f"   {app:22s} {min(times):5.2f} s  {import_us / 1e6:5.2f} s   "
            f"{(heavy[0] if heavy else '') or '-'}"
        )


def _job_figures(folder: Path) -> tuple[list[float], list[float]]:
    """(seconds per job, MLflow seconds per job) of the multirun in ``folder``."""
    sweeps = sorted(folder.glob("outputs/multirun/*/*/"), key=lambda p: p.stat().st_mtime)
    latest = sweeps[-1] if sweeps else folder  # this run's multirun, not an earlier one's
    # a tracked job keeps result.json in its run's artifacts, linked from its folder
    found = [*latest.glob("*/result.json"), *latest.glob("*/artifacts/result.json")]
    results = [json.loads(p.read_text()) for p in found]
    totals = [result["seconds"]["total"] for result in results]
    evaluated = sorted(
        (r["arm"], r["seed"], r["metrics"].get("eval/section_time_s")) for r in results
    )
    print("   eval/section_time_s per run: " + ", ".join(
        f"{arm} {seed} {'-' if t is None else f'{t:.6f}'}" for arm, seed, t in evaluated
    ))  # fmt: skip
    mlflow_s: list[float] = []
    db = folder / "outputs" / "mlflow.db"
    if db.is_file():
        with sqlite3.connect(db) as connection:
            mlflow_s = [
                row[0]
                for row in connection.execute(
                    "SELECT m.value FROM latest_metrics m JOIN tags t ON t.run_uuid = m.run_uuid"
                    " WHERE m.key = 'time/mlflow_s' AND t.key = 'multirun' AND t.value = ?",
                    (str(latest).rstrip("/"),),
                )
            ]
    return totals, mlflow_s


def main_job(folder: Path, numba_cache: Path, *overrides: str) -> float:
    """Run ``macrolab`` in ``folder``; print and return its wall time."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(numba_cache)}
    started_load = load()
    began = time.perf_counter()
    done = subprocess.run(
        [str(BIN / "macrolab"), *overrides], cwd=folder, env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - began
    if done.returncode != 0:
        raise SystemExit(f"macrolab failed:\n{done.stderr[-3000:]}")
    totals, mlflow_s = _job_figures(folder)
    compiled = "compiling (first run only)" in done.stderr
    print(
        f"   {wall:6.1f} s wall ({started_load} at the start, {load()} at the end); "
        f"{len(totals)} jobs, {statistics.mean(totals):5.1f} s a job; MLflow per job "
        f"{statistics.mean(mlflow_s) if mlflow_s else float('nan'):.2f} s "
        f"(max {max(mlflow_s) if mlflow_s else float('nan'):.2f}); compile line printed: {compiled}"
    )
    return wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--main-job", action="store_true", help="time the main job too")
    parser.add_argument("--n-jobs", type=int, nargs="*", default=[], help="warm runs per n_jobs")
    parser.add_argument("--skip-startup", action="store_true")
    args = parser.parse_args(argv)
    if not args.skip_startup:
        startup()
    if not (args.main_job or args.n_jobs):
        return 0
    with tempfile.TemporaryDirectory(prefix="bench_main_") as scratch:
        root = Path(scratch)
        cache = root / "numba"
        cache.mkdir()
        if args.main_job:
            print("2. the main job (macrolab: 2 arms x 5 seeds x 8,000 episodes; targets 90 s "
                  "cold, 60 s warm)")  # fmt: skip
            for name in ("cold", "warm"):
                folder = root / name
                folder.mkdir()
                print(f"  {name}:")
                main_job(folder, cache)
            print("  warm, outputs cached (demonstration, Fig. 4, library searches):")
            main_job(root / "warm", cache)
        walls = {}
        for n_jobs in args.n_jobs:
            folder = root / f"n_jobs_{n_jobs}"
            folder.mkdir()
            if not any(cache.iterdir()):  # the numba cache filled first
                (root / "fill").mkdir()
                print("  filling the numba cache:")
                main_job(root / "fill", cache)
            print(f"  warm, hydra.launcher.n_jobs={n_jobs}:")
            walls[n_jobs] = main_job(folder, cache, f"hydra.launcher.n_jobs={n_jobs}")
        if len(walls) > 1:
            first, *rest = walls
            for other in rest:
                print(f"   n_jobs={first} / n_jobs={other}: {walls[first] / walls[other]:.2f}x")
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
