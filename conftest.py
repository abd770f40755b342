"""The whole suite's settings (tests/ and plugins/*/tests/ alike)."""

from __future__ import annotations

import os

from hypothesis import settings

# Property tests draw the same examples on every run (a suite that passes passes again, and CI
# cannot fail on a new draw) and have no time limit per example (a loaded machine is not a
# failure). MACROLAB_HYPOTHESIS_PROFILE=explore draws new examples each run, to look for bugs.
settings.register_profile("repeatable", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("MACROLAB_HYPOTHESIS_PROFILE", "repeatable"))
