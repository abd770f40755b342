"""Leak checks for TORCS runs: which torcs-bin processes exist, which UDP ports are bound.

Used by the tests and the benchmarks (restart loops must leave no process and no port behind).
Linux only: both read ``/proc``.
"""

from __future__ import annotations

from pathlib import Path


def torcs_pids() -> set[int]:
    """PIDs of every live torcs-bin on the machine (other users' too: compare sets)."""
    pids = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            command = (proc / "cmdline").read_bytes().split(b"\0")[0]
            status = (proc / "status").read_text()
        except OSError:
            continue
        if command.endswith(b"torcs-bin") and "zombie" not in status:
            pids.add(int(proc.name))
    return pids


def udp_port_open(port: int) -> bool:
    """Whether a local UDP socket is bound to ``port`` (from /proc/net/udp and udp6)."""
    wanted = f":{port:04X}"
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            columns = line.split()
            if len(columns) > 1 and columns[1].endswith(wanted):
                return True
    return False
