"""The code's shape: no function in src/ over 80 lines, except the listed numba kernels, and no
``getattr``/``hasattr`` probe outside the allow-list whose kinds docs/architecture.md explains.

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


# -- getattr / hasattr probes ------------------------------------------------------------------
#
# A component whose protocol is known is used through that protocol: an optional member is an
# optional protocol of macrolab.protocols checked with isinstance (TiledDiscretiser,
# CrashCostReward, TrackSimulator, ...), never a getattr with a default. What may still probe
# (docs/architecture.md, "Probes that stay"), each key "path:function:attribute" (``*``: a name
# computed at run time):

ERRORS = "an exception's optional fields (YAML, OmegaConf, HTTP and SQL errors)"
PYTHON = "Python's own objects: modules, import specs, classes' names, modules and annotations"
FIELDS = "a dataclass's own fields, by name"
WRAPPERS = (
    "gymnasium's attribute access through wrappers (get_wrapper_attr), or an env that has none"
)
CHECKS = "a conformance check saying what a plugin returned (dtype, shape) or lacks"
OTHERS = "another library's objects (highway-env's vehicle, pygame's keys, a ConfigStore node, model input, loky's executor)"
CONFIG = "the shape of a config value"
CAR = "a simulator's car: each simulator's own parameters dataclass (grip and steering geometry)"

PROBES_THAT_STAY: dict[str, str] = {
    "macrolab/__init__.py:_RegisterWhenGymnasiumIsImported.find_spec:exec_module": PYTHON,
    "macrolab/__init__.py:_RegisterWhenGymnasiumIsImported.find_spec:loader": PYTHON,
    "macrolab/apps/hydra_app.py:_composition_error:full_key": ERRORS,
    "macrolab/apps/hydra_app.py:_yaml_error:context": ERRORS,
    "macrolab/apps/hydra_app.py:_yaml_error:problem": ERRORS,
    "macrolab/apps/hydra_app.py:_yaml_error:problem_mark": ERRORS,
    "macrolab/apps/hydra_app.py:hydra_app.decorator:__name__": PYTHON,
    "macrolab/apps/schemas.py:_schema_nodes:node": OTHERS,
    "macrolab/apps/schemas.py:_write_cache:__file__": PYTHON,
    "macrolab/apps/schemas.py:_write_plugin_kinds:__file__": PYTHON,
    "macrolab/config.py:to_container:full_key": ERRORS,
    "macrolab/demonstrations/keyboard.py:RecordSession.__init__:*": OTHERS,
    "macrolab/demonstrations/scripted.py:DriverProfile.__post_init__:*": FIELDS,
    "macrolab/demonstrations/scripted.py:ScriptedDriver.__init__:mu": CAR,
    "macrolab/demonstrations/scripted.py:ScriptedDriver.__init__:steer_lock_rad": CAR,
    "macrolab/demonstrations/scripted.py:ScriptedDriver.__init__:wheelbase_m": CAR,
    "macrolab/execution/compiled.py:overridden_method:*": PYTHON,
    "macrolab/execution/results.py:Curves.arrays:*": FIELDS,
    "macrolab/execution/results.py:Curves.grown:*": FIELDS,
    "macrolab/execution/results.py:Curves.truncated_to:*": FIELDS,
    "macrolab/execution/settings.py:TrainingSettings.fingerprint_view:*": FIELDS,
    "macrolab/execution/settings.py:TrainingSettings.from_config:*": FIELDS,
    "macrolab/compiling.py:lock_cache_index:macrolab_locked": PYTHON,
    "macrolab/experiment/interrupts.py:exit_if_multirun_done:__spec__": PYTHON,
    "macrolab/experiment/interrupts.py:exit_if_multirun_done:name": PYTHON,
    "macrolab/experiment/interrupts.py:stop_idle_workers:_executor": OTHERS,
    "macrolab/experiment/pipeline.py:beam_settings:__len__": CONFIG,
    "macrolab/experiment/policy_model.py:_observations:columns": OTHERS,
    "macrolab/experiment/tracking.py:check_server_answers:reason": ERRORS,
    "macrolab/experiment/tracking.py:create_sqlite_store:orig": ERRORS,
    "macrolab/generation/library.py:_parse:problem": ERRORS,
    "macrolab/generation/library.py:_parse:problem_mark": ERRORS,
    "macrolab/protocols.py:check_distance:dtype": CHECKS,
    "macrolab/protocols.py:check_distance:shape": CHECKS,
    "macrolab/protocols.py:check_selector:dtype": CHECKS,
    "macrolab/protocols.py:check_selector:shape": CHECKS,
    "macrolab/protocols.py:check_simulator:*": CHECKS,
    "macrolab/registry.py:_fits_number:__name__": PYTHON,
    "macrolab/registry.py:_provider_of:__module__": PYTHON,
    "macrolab/registry.py:_type_hints:__annotations__": PYTHON,
    "macrolab/registry.py:_type_hints:__module__": PYTHON,
    "macrolab/simulators/base.py:with_noise:*": PYTHON,
    "macrolab/simulators/common.py:check_car_numbers:*": FIELDS,
    "macrolab/simulators/common.py:check_car_numbers:substeps": FIELDS,
    "macrolab/simulators/common.py:track_scales:mu": CAR,
    "macrolab/simulators/common.py:wrapper_attr:*": WRAPPERS,
    "macrolab/simulators/common.py:wrapper_attr:get_wrapper_attr": WRAPPERS,
    "macrolab/simulators/highway_racetrack.py:HighwayRacetrackEnv._body_rates:lateral_speed": OTHERS,
    "macrolab/simulators/pymunk_car.py:PymunkCarParameters.__post_init__:*": FIELDS,
}

KINDS = {ERRORS, PYTHON, FIELDS, WRAPPERS, CHECKS, OTHERS, CONFIG, CAR}


def probes(tree: ast.Module, where: str) -> Iterator[str]:
    """ "path:function:attribute" of every ``getattr``/``hasattr`` call in a module (``*``: an
    attribute name that is not a string literal)."""

    def walk(node: ast.AST, prefix: str) -> Iterator[str]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
                continue
            if (
                isinstance(child, ast.Call)
                and isinstance(child.func, ast.Name)
                and child.func.id in ("getattr", "hasattr")
                and len(child.args) >= 2
            ):
                name = child.args[1]
                literal = isinstance(name, ast.Constant) and isinstance(name.value, str)
                attribute = name.value if literal else "*"  # type: ignore[union-attr]
                yield f"{where}:{prefix.rstrip('.') or '<module>'}:{attribute}"
            yield from walk(child, prefix)

    yield from walk(tree, "")


def all_probes() -> set[str]:
    """Every probe in src/."""
    found: set[str] = set()
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        found.update(probes(tree, path.relative_to(SRC).as_posix()))
    return found


def test_no_getattr_or_hasattr_probe_outside_the_allow_list():
    unexplained = sorted(all_probes() - PROBES_THAT_STAY.keys())
    assert not unexplained, (
        "getattr/hasattr probes not in the allow-list: a component's optional member is an "
        "optional protocol (macrolab.protocols) checked with isinstance; a probe on something "
        "that is no component goes in PROBES_THAT_STAY under a kind docs/architecture.md "
        f"explains: {unexplained}"
    )


def test_every_listed_probe_is_still_there():
    """An entry whose probe was removed or moved goes from the list."""
    stale = sorted(PROBES_THAT_STAY.keys() - all_probes())
    assert not stale, f"remove from PROBES_THAT_STAY (no such probe any more): {stale}"


def test_every_probe_that_stays_has_a_documented_kind():
    assert set(PROBES_THAT_STAY.values()) <= KINDS
    doc = (SRC.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert "Probes that stay" in doc


def test_probes_are_found_with_their_function_and_attribute():
    """The finder on a known snippet: literal names, computed names, nesting."""
    source = (
        "def f(x):\n    return getattr(x, 'a', 1)\n"
        "class C:\n    def g(self, n):\n        return hasattr(self, n)\n"
    )
    assert set(probes(ast.parse(source), "m.py")) == {"m.py:f:a", "m.py:C.g:*"}
