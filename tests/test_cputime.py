"""``cpu_seconds`` counts a child process (a simulator such as TORCS) while it runs and after it
ended, once."""

from __future__ import annotations

import subprocess
import sys
import time

from macrolab.cputime import cpu_seconds

BUSY = "import time\nend = time.process_time() + 0.4\nwhile time.process_time() < end: pass\n"


def test_an_ended_child_process_counts():
    before = cpu_seconds()
    subprocess.run([sys.executable, "-c", BUSY], check=True)
    assert cpu_seconds() - before >= 0.4  # the child's 0.4 s of CPU, and its start-up


def test_a_running_child_counts_while_it_runs_and_once_after():
    before = cpu_seconds()
    child = subprocess.Popen([sys.executable, "-c", BUSY + "print(flush=True)\ntime.sleep(30)"],
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        child.stdout.readline()  # its busy part is done; it sleeps now
        running = cpu_seconds() - before
        assert running >= 0.4
    finally:
        child.kill()
        child.wait()
    time.sleep(0.01)
    assert running <= cpu_seconds() - before < running + 0.2  # not counted twice
