"""The console: bars on a terminal only (no carriage return in a log), a line per long step."""

from __future__ import annotations

import fcntl
import io
import logging
import os
import pty
import struct
import termios
import time

from macrolab.console import progress_bar, stage, waiting


def test_a_bar_draws_on_a_terminal_and_not_in_a_log():
    log = io.StringIO()  # a log file or a pipe: not a terminal
    for _ in progress_bar(range(50), desc="work", delay=0.0, file=log):
        pass
    assert log.getvalue() == ""
    main, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    terminal = os.fdopen(secondary, "w")
    for _ in progress_bar(range(50), desc="work", delay=0.0, file=terminal, mininterval=0):
        pass
    terminal.flush()
    shown = os.read(main, 65536).decode(errors="replace")
    terminal.close()
    os.close(main)
    assert "work" in shown and "\r" in shown


def test_a_long_step_is_logged_and_a_short_one_is_not(caplog):
    logger = logging.getLogger("macrolab.test")
    with caplog.at_level(logging.INFO, logger="macrolab.test"):
        with waiting("quick", after_s=5.0, logger=logger):
            pass
        with waiting("slow", after_s=0.05, logger=logger):
            time.sleep(0.2)
        with stage(logger, "train") as info:
            info["details"] = "8000 episodes"
    assert [r.getMessage().split(":")[0] for r in caplog.records] == ["slow", "train"]
    assert caplog.records[1].getMessage().startswith("train: 8000 episodes (")
