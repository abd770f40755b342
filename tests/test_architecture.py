"""The code's shape: no function in src/ over 80 lines, except the listed numba kernels.

A long function mixes several steps; each should be a function with a name. Numba kernels may
need length (a loop that keeps its state in local scalars, which a split would have to pass
through tuples or arrays): each has its reason below and in docs/architecture.md. Today's
other offenders are in :data:`STILL_TOO_LONG`, a temporary list to empty: shorten one, then
delete its entry (the second test fails until the entry goes).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
MAX_LINES = 80

#: Numba kernels allowed to be longer, each with its reason ("path:qualified name": reason).
NUMBA_KERNELS: dict[str, str] = {
    "macrolab/simulators/track_driving/compiled.py:_integrate": (
        "one tick of the bicycle model: its substep loop keeps the car's eight state variables "
        "in local scalars, which a split would pass through the state array or 8-tuples"
    ),
}

#: Functions still over the limit, with the area whose work shortens them (temporary: trim it).
STILL_TOO_LONG: dict[str, str] = {}


def functions(tree: ast.Module) -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """Every function and method of a module, nested ones too, with its qualified name."""

    def walk(node: ast.AST, prefix: str) -> Iterator[tuple[str, ast.AST]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                yield f"{prefix}{child.name}", child
                yield from walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)

    yield from walk(tree, "")  # type: ignore[misc]


def function_lengths() -> dict[str, int]:
    """Lines from ``def`` to the last line of the body, per "path:qualified name" in src/."""
    lengths = {}
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        where = path.relative_to(SRC).as_posix()
        for name, node in functions(tree):
            lengths[f"{where}:{name}"] = node.end_lineno - node.lineno + 1
    return lengths


def is_numba_kernel(key: str) -> bool:
    """Whether the function ``key`` names is decorated with numba's ``njit`` or ``jit``."""
    where, name = key.split(":")
    tree = ast.parse((SRC / where).read_text(encoding="utf-8"))
    node = dict(functions(tree))[name]
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def test_no_function_in_src_is_over_80_lines_unless_listed():
    lengths = function_lengths()
    too_long = {
        key: n
        for key, n in lengths.items()
        if n > MAX_LINES and key not in NUMBA_KERNELS and key not in STILL_TOO_LONG
    }
    assert not too_long, (
        f"functions over {MAX_LINES} lines (split them into named steps): "
        + ", ".join(f"{key} ({n} lines)" for key, n in sorted(too_long.items()))
    )


@pytest.mark.parametrize("listed", ["NUMBA_KERNELS", "STILL_TOO_LONG"])
def test_every_listed_function_exists_and_is_still_too_long(listed):
    """An entry whose function was shortened, renamed or removed goes from the list."""
    lengths = function_lengths()
    stale = {
        key: lengths.get(key)
        for key in globals()[listed]
        if lengths.get(key) is None or lengths[key] <= MAX_LINES
    }
    assert not stale, f"remove from {listed} (now short enough or gone): {stale}"


def test_the_allowed_long_functions_are_numba_kernels_with_a_reason():
    for key, reason in NUMBA_KERNELS.items():
        assert is_numba_kernel(key), f"{key} is not a numba kernel"
        assert len(reason.split()) >= 5, f"{key}: say why it is long"


def test_lengths_are_counted_from_def_to_the_last_line():
    """The counter on a known snippet: decorators excluded, nested and method names qualified."""
    source = "class A:\n    @staticmethod\n    def f():\n        def g():\n            pass\n\n        return 1\n"
    found = {name: node.end_lineno - node.lineno + 1 for name, node in functions(ast.parse(source))}
    assert found == {"A.f": 5, "A.f.g": 2}
