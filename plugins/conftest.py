"""Collect each plugin's tests only where that plugin is installed.

``pytest`` from the repository root collects ``plugins/`` too (``testpaths``), but
``pip install -e ".[test]"`` installs macrolab alone: a plugin's tests import the plugin, so
without it they could not even be collected. Each ``plugins/<name>/`` folder holding a
``pyproject.toml`` is a plugin; while its distribution is not installed, its tests are skipped
with one reason that says how to install it. CI sets ``MACROLAB_REQUIRE_PLUGINS=1`` (see
``.ci/run``): there a plugin that is not installed is a collection error, never a skip, so a
broken plugin install cannot pass unnoticed.
"""

from __future__ import annotations

import importlib.metadata
import os
import tomllib
from pathlib import Path

import pytest

REQUIRE_PLUGINS = "MACROLAB_REQUIRE_PLUGINS"
PLUGINS_DIR = Path(__file__).resolve().parent


def plugin_not_installed(folder: Path) -> str | None:
    """Why the plugin in ``folder`` cannot be tested here, or None (installed, or no plugin)."""
    pyproject = folder / "pyproject.toml"
    if not pyproject.is_file():
        return None
    name = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {}).get("name")
    if not name:
        return f"{pyproject} names no [project] name"
    try:
        importlib.metadata.distribution(name)
    except importlib.metadata.PackageNotFoundError:
        return (
            f"plugin {name} is not installed, so its tests are not run "
            f"(pip install -e {os.path.relpath(folder)} to run them)"
        )
    return None


class PluginNotInstalled(pytest.Directory):
    """A plugin folder whose plugin is missing: one skip (one error under CI), no imports."""

    problem: str = ""

    def collect(self):  # type: ignore[override]
        if os.environ.get(REQUIRE_PLUGINS) == "1":
            raise self.CollectError(f"{self.problem}; {REQUIRE_PLUGINS}=1 requires every plugin")
        pytest.skip(self.problem)


def pytest_collect_directory(path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    """Stand in for ``plugins/<name>/`` when that plugin is not installed."""
    if path.resolve().parent != PLUGINS_DIR:
        return None
    problem = plugin_not_installed(path)
    if problem is None:
        return None
    node = PluginNotInstalled.from_parent(parent, path=path)
    node.problem = problem
    return node
