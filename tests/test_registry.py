"""The component registries: lookup, parameter checks, plugin failure modes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from macrolab import registry
from macrolab.errors import ConfigError, UnknownComponentError


@pytest.fixture(autouse=True)
def _forget_test_components(scratch_registry):
    """Every test here registers parts: drop them afterwards (tests/conftest.py)."""
    yield


def test_every_kind_has_a_registry() -> None:
    for kind in registry.KINDS:
        assert registry.registry(kind).kind == kind


def test_unknown_kind_names_the_known_ones() -> None:
    with pytest.raises(UnknownComponentError, match="known kinds: simulator"):
        registry.registry("nope")


def test_a_component_without_a_docstring_has_no_summary_of_its_base(scratch_registry) -> None:
    """``macrolab-components`` lists a subclass's own docstring, never its base class's."""

    class Base:
        """The base's docstring."""

    @scratch_registry.register("distance", "_test_undocumented")
    class Undocumented(Base):
        pass

    assert scratch_registry.get("distance", "_test_undocumented").summary == ""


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

    @registry.register("distance", "_test_two_required")
    def two_required(scale: float, shift: float, offset: float = 0.0) -> Scaled:
        """Needs two keys."""
        return Scaled(scale, offset)

    with pytest.raises(ConfigError, match="missing required keys 'scale', 'shift'$"):
        registry.build("distance", {"name": "_test_two_required"})  # both at once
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


def test_check_config_checks_without_building() -> None:
    built: list[int] = []

    @registry.register("learner", "_test_checked")
    def make(*, n_states: int, n_macros: int, rate: float = 0.1) -> None:
        built.append(1)

    component = registry.check_config(
        "learner", {"name": "_test_checked", "rate": 0.5}, supplied={"n_states", "n_macros"}
    )
    assert component.name == "_test_checked" and not built
    with pytest.raises(
        ConfigError, match="learner._test_checked: unknown key 'rat'; accepted keys: rate"
    ):
        registry.check_config(
            "learner", {"name": "_test_checked", "rat": 0.5}, supplied={"n_states", "n_macros"}
        )
    with pytest.raises(ConfigError, match="missing required keys 'n_states', 'n_macros'"):
        registry.check_config("learner", {"name": "_test_checked"})
    with pytest.raises(ConfigError, match="learner: missing 'name'"):
        registry.check_config("learner", {"rate": 0.5})


def test_config_key_colliding_with_context_is_refused() -> None:
    @registry.register("discretiser", "_test_collide")
    def make(feature_names: tuple[str, ...] = (), n_states: int = 4) -> int:
        return n_states

    assert registry.build("discretiser", {"name": "_test_collide", "n_states": 7}) == 7
    with pytest.raises(ConfigError, match="key 'n_states' is supplied by macrolab at build time"):
        registry.build("discretiser", {"name": "_test_collide", "n_states": 7}, n_states=3)


def test_provider_is_the_defining_module_for_builtins() -> None:
    # Built-ins stay attributed to macrolab even when imported while a plugin is loading.
    assert registry.get("learner", "monte_carlo").provider == "macrolab"
    assert registry.get("learner", "monte_carlo").entry_point is None
    with registry.provider("some-plugin", "x = y"):

        @registry.register("learner", "_test_in_context")
        def make() -> None:
            """Defined outside macrolab, inside a plugin's loading."""

    assert registry.get("learner", "_test_in_context").provider == "some-plugin"
