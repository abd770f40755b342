"""CPU time of this process and its child processes (a simulator such as TORCS), for measuring
work in a way the machine's load does not inflate, unlike wall time."""

from __future__ import annotations

import os
import resource
from pathlib import Path

_PROC = Path("/proc/self/task")


def cpu_seconds() -> float:
    """User + system CPU seconds of this process, of its children that have ended (and were
    waited for), and of those still running (read from ``/proc`` on Linux; elsewhere only the
    ended ones count).

    A child is counted once: while it runs from ``/proc``, once waited for by the kernel's
    ``RUSAGE_CHILDREN``."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    ended = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + ended.ru_utime + ended.ru_stime + _running_children_s()


def _running_children_s() -> float:
    """CPU seconds of the running children, from ``/proc/<pid>/stat`` (utime, stime)."""
    try:
        tasks = list(_PROC.iterdir())
    except OSError:
        return 0.0
    pids: set[str] = set()
    for task in tasks:
        try:
            pids.update((task / "children").read_text().split())
        except OSError:
            continue
    ticks = 0
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue  # it ended between the two reads: RUSAGE_CHILDREN has it once waited for
        fields = stat.rsplit(")", 1)[-1].split()  # after the command name, which may hold spaces
        ticks += int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15 of stat
    return ticks / os.sysconf("SC_CLK_TCK")
