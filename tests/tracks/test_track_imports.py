"""The modules of ``macrolab.tracks`` import one way (issue 18): geometry < torcs_xml < loading."""

from __future__ import annotations

import ast
from pathlib import Path

import macrolab.tracks

FOLDER = Path(macrolab.tracks.__file__).parent
ORDER = ("kernels", "geometry", "torcs_xml", "loading")


def _imported_track_modules(module: str) -> set[str]:
    """The ``macrolab.tracks.*`` modules that ``module`` imports anywhere (top level or inside
    a function), by name."""
    tree = ast.parse((FOLDER / f"{module}.py").read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "macrolab.tracks":
                found.update(alias.name for alias in node.names)
            elif node.module.startswith("macrolab.tracks."):
                found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("macrolab.tracks."):
                    found.add(alias.name.split(".")[2])
    return found & set(ORDER)


def test_each_module_imports_only_the_ones_below_it() -> None:
    for rank, module in enumerate(ORDER):
        above = set(ORDER[rank:])
        assert not _imported_track_modules(module) & above, module


def test_geometry_does_not_import_the_xml_reader() -> None:
    assert "torcs_xml" not in _imported_track_modules("geometry")
    assert "geometry" in _imported_track_modules("torcs_xml")
