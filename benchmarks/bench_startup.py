"""Start-up of the apps' ``--help`` (issue 21's target: under 1 s warm), against ``python -c pass``.

    python benchmarks/bench_startup.py            # 5 runs each, the median; the load average
    python benchmarks/bench_startup.py --runs 9 --top 15

Each app's ``--help`` runs as a whole command in a fresh process, after one warm-up run (which
writes the schema cache ``--help`` reads, see ``macrolab.apps.schemas``). Printed: the median
wall and CPU (user + system) time of each, the wall ratio to the interpreter's own start-up
measured in the same run, and the slowest imports of each app's ``--help`` by
``python -X importtime`` (cumulative). On a loaded machine the wall time is the CPU time
stretched by the load; the CPU time is close to the wall time of an idle one.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

APPS = {
    "macrolab --help": ["-m", "macrolab.apps.main", "--help"],
    "macrolab-generate --help": ["-m", "macrolab.apps.generate", "--help"],
    "macrolab-record --help": ["-m", "macrolab.apps.record", "--help"],
    "macrolab-train --help": ["-m", "macrolab.apps.train", "--help"],
}
BASELINE = ("python -c pass", ["-c", "pass"])


def wall_s(args: list[str]) -> float:
    """One run's wall time in s (its output discarded; a failure stops the benchmark)."""
    return run_s(args)[0]


def run_s(args: list[str]) -> tuple[float, float]:
    """One run's (wall, CPU) time in s; CPU (user + system) is what a loaded machine inflates
    least, so both are printed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    subprocess.run([sys.executable, *args], check=True, capture_output=True)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def top_imports(args: list[str], top: int) -> list[tuple[float, str]]:
    """The ``top`` top-level imports with the largest cumulative time (s) in one run."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", *args], check=True, capture_output=True, text=True
    )
    rows = []
    for line in done.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line.split(":", 1)[1].split("|")
        if not name.startswith("  "):  # one space: imported by the program, not by a module
            rows.append((int(cumulative) / 1e6, name.strip()))
    return sorted(rows, reverse=True)[:top]


def main() -> None:
    """Measure, then print one line per command and the import tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--top", type=int, default=10)
    options = parser.parse_args()
    for args in APPS.values():
        wall_s(args)  # warm: the OS file cache, numba's cache, the schema cache
    runs = [run_s(BASELINE[1]) for _ in range(options.runs)]
    baseline = statistics.median(wall for wall, _ in runs)
    baseline_cpu = statistics.median(cpu for _, cpu in runs)
    load = os.getloadavg()
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {options.runs} runs each, medians"
    )
    print(f"{BASELINE[0]:<28} wall {baseline:6.3f} s  cpu {baseline_cpu:6.3f} s  (baseline)")
    for label, args in APPS.items():
        runs = [run_s(args) for _ in range(options.runs)]
        wall = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        verdict = "under 1 s" if wall < 1.0 else "OVER 1 s"
        print(
            f"{label:<28} wall {wall:6.3f} s  cpu {cpu:6.3f} s  "
            f"{wall / baseline:5.1f}x baseline wall  (wall {verdict})"
        )
    for label, args in APPS.items():
        print(f"\nslowest top-level imports of {label} (cumulative, -X importtime):")
        for seconds, name in top_imports(args, options.top):
            print(f"  {seconds:6.3f} s  {name}")
    load = os.getloadavg()
    print(f"\nload average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
