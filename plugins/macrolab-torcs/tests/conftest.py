"""The TORCS fixtures: a real TORCS 1.3.7 with the macrolab_scr robot, or a skip that says why.

Without TORCS (or without the built robot) the TORCS tests are skipped with the one-line reason
``find_installation`` gives; with ``MACROLAB_REQUIRE_TORCS=1`` (set by ``.ci/run`` after
``macrolab-torcs setup``) they fail instead, so CI cannot pass by skipping them.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from macrolab_torcs.installation import Installation, TorcsMissing, find_installation

os.environ.setdefault("MPLBACKEND", "Agg")


def require_torcs() -> Installation:
    """The installation, or skip (fail under MACROLAB_REQUIRE_TORCS=1) naming what is missing."""
    try:
        return find_installation()
    except TorcsMissing as error:
        if os.environ.get("MACROLAB_REQUIRE_TORCS") == "1":
            pytest.fail(f"MACROLAB_REQUIRE_TORCS=1 but {error}", pytrace=False)
        pytest.skip(f"TORCS is not set up: {error}")


@pytest.fixture(scope="session")
def torcs_installation() -> Installation:
    return require_torcs()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under pytest-xdist, one worker runs every TORCS test: they compare the machine's
    ``torcs-bin`` processes before and after, so must not overlap (root conftest.py)."""
    here = Path(__file__).resolve().parent
    for item in items:
        if here in item.path.resolve().parents:
            item.add_marker(pytest.mark.xdist_group("torcs"))
