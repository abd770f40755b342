"""Throwaway plugin distributions: real files on ``sys.path``, found by importlib.metadata.

A "distribution" here is what ``pip install`` leaves in site-packages: the plugin's modules and
a ``<name>-<version>.dist-info`` folder with ``METADATA``, ``entry_points.txt`` and
``top_level.txt``. Tests put such a folder on ``PYTHONPATH`` of a fresh interpreter, so entry
points, the registry and Hydra's plugin scan see exactly what they would after an install.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from collections.abc import Mapping
from pathlib import Path

import pytest


def make_distribution(
    site: Path,
    name: str,
    files: Mapping[str, str],
    entry_points: Mapping[str, Mapping[str, str]],
    version: str = "0.1.0",
) -> None:
    """Write distribution ``name`` into the folder ``site``: ``files`` plus its dist-info."""
    for relative, text in files.items():
        path = site / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n", encoding="utf-8"
    )
    lines = []
    for group, points in entry_points.items():
        lines.append(f"[{group}]")
        lines.extend(f"{key} = {value}" for key, value in points.items())
        lines.append("")
    (info / "entry_points.txt").write_text("\n".join(lines), encoding="utf-8")
    tops = sorted({Path(relative).parts[0].removesuffix(".py") for relative in files})
    (info / "top_level.txt").write_text("\n".join(tops) + "\n", encoding="utf-8")


def run_python(
    site: Path, code: str | None = None, *, module: str | None = None, args: list[str] = ()
) -> subprocess.CompletedProcess[str]:
    """Run ``code`` (or ``python -m module args``) in a fresh interpreter seeing ``site``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
    env["PYTHONWARNINGS"] = "default"
    command = [sys.executable]
    command += ["-c", textwrap.dedent(code)] if code is not None else ["-m", module, *args]
    return subprocess.run(command, capture_output=True, text=True, env=env, cwd=site, timeout=120)


class Site:
    """A folder of throwaway distributions, and a fresh interpreter that sees it."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def install(
        self,
        name: str,
        files: Mapping[str, str],
        entry_points: Mapping[str, Mapping[str, str]],
        version: str = "0.1.0",
    ) -> None:
        make_distribution(self.path, name, files, entry_points, version)

    def run(
        self, code: str | None = None, *, module: str | None = None, args: list[str] = ()
    ) -> subprocess.CompletedProcess[str]:
        return run_python(self.path, code, module=module, args=list(args))


@pytest.fixture
def site(tmp_path: Path) -> Site:
    """An empty folder to install throwaway distributions into."""
    folder = tmp_path / "site"
    folder.mkdir()
    return Site(folder)
