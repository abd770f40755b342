"""A job's ``time/cpu_s`` counts a simulator process's CPU once that process has ended."""

from __future__ import annotations

import subprocess
import sys

from macrolab.experiment.pipeline import cpu_seconds

BUSY = "import time\nend = time.process_time() + 0.4\nwhile time.process_time() < end: pass"


def test_an_ended_child_process_counts_in_the_job_cpu_time():
    before = cpu_seconds()
    subprocess.run([sys.executable, "-c", BUSY], check=True)
    assert cpu_seconds() - before >= 0.4  # the child's 0.4 s of CPU, and its start-up
