"""The component registries: lookup, parameter checks, plugin failure modes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from macrolab import registry
from macrolab.errors import ConfigError, UnknownComponentError


def test_every_kind_has_a_registry() -> None:
    for kind in registry.KINDS:
        assert registry.registry(kind).kind == kind


def test_unknown_kind_names_the_known_ones() -> None:
    with pytest.raises(UnknownComponentError, match="known kinds: simulator"):
        registry.registry("nope")


def test_register_build_and_check_parameters() -> None:
    with registry.provider("test-suite"):

        @registry.register("distance", "_test_scaled")
        class Scaled:
            """A test distance."""

            def __init__(self, scale: float, offset: float = 0.0) -> None:
                self.scale = scale
                self.offset = offset

    component = registry.get("distance", "_test_scaled")
    assert component.provider == "test-suite"
    assert component.summary == "A test distance."
    built = registry.build("distance", {"name": "_test_scaled", "scale": 2.0})
    assert built.scale == 2.0 and built.offset == 0.0
    with pytest.raises(ConfigError, match="unknown key 'scael'; accepted keys: offset, scale"):
        registry.build("distance", {"name": "_test_scaled", "scael": 2.0})
    with pytest.raises(ConfigError, match="missing required key 'scale'"):
        registry.build("distance", {"name": "_test_scaled"})
    with pytest.raises(
        UnknownComponentError, match="unknown distance 'nope'; known distance names: .*_test_scaled"
    ):
        registry.build("distance", {"name": "nope"})


def test_context_is_passed_only_where_accepted() -> None:
    @registry.register("reward", "_test_ctx")
    def make(weight: float, simulator: object = None) -> tuple[float, object]:
        return weight, simulator

    assert registry.build(
        "reward", {"name": "_test_ctx", "weight": 1.0}, simulator="S", other=1
    ) == (1.0, "S")


def test_name_clash_keeps_the_first_and_warns() -> None:
    @registry.register("selector", "_test_clash")
    def first() -> str:
        return "first"

    with (
        registry.provider("other-plugin", "x = other.mod"),
        pytest.warns(
            registry.PluginWarning, match="'other-plugin' .*'x = other.mod'.* already provided"
        ),
    ):

        @registry.register("selector", "_test_clash")
        def second() -> str:
            return "second"

    assert registry.build("selector", {"name": "_test_clash"}) == "first"


def test_components_command_lists_every_kind() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "macrolab.apps.components"],
        capture_output=True,
        text=True,
        check=True,
    )
    for kind in registry.KINDS:
        assert f"{kind}:" in result.stdout


def test_components_command_rejects_unknown_kind() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "macrolab.apps.components", "--kind", "nope"],
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0 and "invalid choice" in result.stderr
