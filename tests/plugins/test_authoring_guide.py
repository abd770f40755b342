"""The authoring guide's example plugin, installed exactly as ``plugins/README.md`` writes it.

Every fenced block of the guide whose first line is ``# file: <path>`` is a file of the example
package. They are laid out as an installed distribution (the ``src/`` packages plus a dist-info
carrying the ``pyproject.toml``'s entry points); then the guide's own tests run against it, and
``macrolab-components --check`` must accept its config.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

GUIDE = Path(__file__).resolve().parents[2] / "plugins" / "README.md"
BLOCK = re.compile(r"^```[a-z]*\n# file: (?P<path>\S+)\n(?P<body>.*?)^```", re.M | re.S)


def guide_files() -> dict[str, str]:
    files = {m["path"]: m["body"] for m in BLOCK.finditer(GUIDE.read_text(encoding="utf-8"))}
    assert {
        "pyproject.toml",
        "src/macrolab_weighted/distances.py",
        "tests/test_weighted_diff.py",
    } <= set(files)
    return files


def install_guide_plugin(site: Any) -> None:
    files = guide_files()
    project = tomllib.loads(files["pyproject.toml"])["project"]
    installed = {
        path.removeprefix("src/"): body for path, body in files.items() if path.startswith("src/")
    }
    site.install(project["name"], installed, project["entry-points"], version=project["version"])
    tests = site.path.parent / "guide_tests"
    tests.mkdir()
    (tests / "test_weighted_diff.py").write_text(files["tests/test_weighted_diff.py"])


def test_the_guides_plugin_passes_its_own_tests_and_the_config_check(site: Any) -> None:
    install_guide_plugin(site)
    tests = site.path.parent / "guide_tests"
    # One interpreter for both (start-up dominates): the guide's tests, then the config check.
    result = site.run(
        f"""
        import sys
        import pytest
        from macrolab.apps import components
        status = pytest.main([{str(tests)!r}, "-q", "-p", "no:cacheprovider", "--rootdir", {str(tests)!r}])
        print("PYTEST-STATUS", int(status), flush=True)
        try:
            components.main(["--check", "--kind", "distance"])
        except SystemExit as exit:
            print("CHECK-STATUS", exit.code)
        else:
            print("CHECK-STATUS", 0)
        """
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4 passed" in result.stdout and "PYTEST-STATUS 0" in result.stdout, result.stdout
    assert "CHECK-STATUS 0" in result.stdout, result.stdout + result.stderr
    assert any(
        line.startswith(
            "ok     distance=weighted_diff (from pkg://macrolab_weighted.conf) -> weighted_diff "
            "(macrolab-weighted 0.1.0, entry point weighted = macrolab_weighted.distances)"
        )
        for line in result.stdout.splitlines()
    ), result.stdout
