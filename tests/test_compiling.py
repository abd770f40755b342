"""The first compilation of a kernel in a process says so, once; a warm cache says nothing."""

from __future__ import annotations

import subprocess
import sys

from macrolab.compiling import MESSAGE

CODE = (
    "from macrolab.tracks.kernels import wrap_angle, wrap_distance\n"
    "import numpy as np\n"
    "wrap_angle(4.0); wrap_distance(np.array([0.0, 100.0]), 120.0)\n"
)


def test_a_cold_cache_prints_one_line_and_a_warm_one_nothing(tmp_path):
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PATH": "/usr/bin:/bin"}

    def run() -> str:
        done = subprocess.run(
            [sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=300
        )
        assert done.returncode == 0, done.stderr
        return done.stderr

    cold = run()
    assert cold.count(MESSAGE) == 1  # two kernels compiled, one line
    assert MESSAGE not in run()
