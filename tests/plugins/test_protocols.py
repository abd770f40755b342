"""The protocols are true of every registered component, built from its own config file.

Each config file of every kind's group (macrolab's and any installed plugin's) is composed as
a user would select it, built with the context the stages pass, and checked against its kind's
protocol; the conformance checks then exercise the built-ins on real inputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from macrolab import protocols, registry
from macrolab.config import to_container
from macrolab.generation.candidates import generate_candidates
from macrolab.generation.synthetic import synthetic_driving_primitives


def group_configs() -> list[tuple[str, str, dict[str, Any]]]:
    """(kind, option, composed node) for every config file with no required (???) value."""
    GlobalHydra.instance().clear()
    found = []
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()
        for kind in registry.KINDS:
            for option in loader.get_group_options(kind):
                node = compose(overrides=[f"+{kind}={option}"])[kind]
                if OmegaConf.missing_keys(node):
                    continue
                found.append((kind, option, to_container(node)))
    return found


CONFIGS = group_configs()


@pytest.fixture(scope="module")
def feature_names() -> tuple[str, ...]:
    env = registry.build("simulator", {"name": "track_driving"})
    names = tuple(env.unwrapped.feature_names)
    env.close()
    return names


def test_every_kind_has_configs_and_a_protocol() -> None:
    assert set(protocols.PROTOCOLS) == set(registry.KINDS)
    assert set(protocols.CONTEXT_PARAMETERS) == set(registry.KINDS)
    kinds = {kind for kind, _, _ in CONFIGS}
    assert kinds >= {"simulator", "distance", "selector", "discretiser", "reward", "learner"}


@pytest.mark.parametrize(
    ("kind", "option", "node"), CONFIGS, ids=[f"{k}={o}" for k, o, _ in CONFIGS]
)
def test_component_built_from_its_config_satisfies_its_protocol(
    kind: str, option: str, node: dict[str, Any], feature_names: tuple[str, ...]
) -> None:
    if kind == "discretiser" and "features" in node:
        usable = [f for f in node["features"] if f in feature_names]
        if len(usable) < len(node["features"]):
            pytest.skip(f"{option} names features track_driving lacks")
    values = {
        "feature_names": feature_names,
        "section_length_m": 390.0,
        "track_scales": {"half_width": 1.0, "corner_speed": 1.0},  # E-Track 5's
        "n_states": 4,
        "n_macros": 3,
    }
    context = {key: values[key] for key in protocols.CONTEXT_PARAMETERS[kind]}
    built = registry.build(kind, node, **context)
    try:
        assert isinstance(built, protocols.PROTOCOLS[kind]), (
            f"{kind}={option} builds a {type(built).__name__}, which lacks the "
            f"{protocols.PROTOCOLS[kind].__name__} protocol's members"
        )
    finally:
        if kind == "simulator":
            built.close()


@pytest.fixture(scope="module")
def generation_inputs():
    primitives = synthetic_driving_primitives(n_races=1, seed=5)
    keep = np.arange(90)
    primitives = type(primitives)(
        primitives.movement_names,
        primitives.movements[keep],
        primitives.duration_ms[keep],
        primitives.race[keep],
    )
    return primitives, generate_candidates(primitives, 500)


@pytest.mark.parametrize("name", registry.registry("distance").names())
def test_every_distance_passes_the_conformance_check(name: str, generation_inputs) -> None:
    primitives, candidates = generation_inputs
    protocols.check_distance(registry.build("distance", {"name": name}), primitives, candidates)


@pytest.mark.parametrize("name", registry.registry("selector").names())
def test_every_selector_passes_the_conformance_check(name: str, generation_inputs) -> None:
    primitives, candidates = generation_inputs
    params = {"progress": False} if name == "kmedoids" else {}
    selector = registry.build("selector", {"name": name, **params})
    distance = registry.build("distance", {"name": "diff"})
    protocols.check_selector(selector, primitives, candidates, distance, 7)


@pytest.mark.parametrize("name", ["track_driving", "highway_racetrack", "pymunk"])
def test_builtin_simulators_pass_the_conformance_check(name: str) -> None:
    env = registry.build("simulator", {"name": name})
    try:
        protocols.check_simulator(env, steps=40)
        for reward in registry.registry("reward").names():
            protocols.check_reward(registry.build("reward", {"name": reward}), env)
    finally:
        env.close()


@pytest.mark.parametrize("name", registry.registry("learner").names())
def test_every_learner_passes_the_conformance_check(name: str) -> None:
    protocols.check_learner(lambda **context: registry.build("learner", {"name": name}, **context))


def test_a_violation_is_reported_plainly(generation_inputs) -> None:
    primitives, candidates = generation_inputs

    class HalfOverridden(registry.get("distance", "diff").factory):
        """Overrides pair but keeps Diff's compiled rows: the two disagree."""

        def pair(self, a_movements, a_duration_ms, b_movements, b_duration_ms) -> float:
            return 2.0 * super().pair(a_movements, a_duration_ms, b_movements, b_duration_ms)

    with pytest.raises(
        protocols.ProtocolViolation, match=r"pair\(0,\d+\)=.* disagrees with one_to_all"
    ):
        protocols.check_distance(HalfOverridden(), primitives, candidates)


def test_every_shipped_config_fits_its_component(capsys) -> None:
    from macrolab.apps import components

    assert components.main(["--check"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert not [line for line in lines if line.startswith("error")]
    checked = {line.split()[1].split("=")[0] for line in lines if line.startswith("ok")}
    assert checked >= {"simulator", "demonstrator", "distance", "selector", "discretiser"}
    # A config with a required value (???) fits, and says what the user must add.
    assert any(line.endswith("needs demonstrator.path=...") for line in lines)
