"""Config schemas made from the components' signatures, and Hydra composing against them."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, Optional

import pytest
from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ValidationError

from macrolab import registry


@pytest.fixture(autouse=True)
def _forget_test_components(scratch_registry):
    """Tests here register parts: drop them afterwards (tests/conftest.py)."""
    yield


def _fields(schema: type) -> dict[str, dataclasses.Field[Any]]:
    return {f.name: f for f in dataclasses.fields(schema)}


def test_schema_has_every_keyword_parameter_its_type_and_default() -> None:
    def factory(
        scale: float,
        offset: float = 0.5,
        steps: int | None = None,
        mode: Literal["a", "b"] = "a",
        edges: Sequence[float] = (1.0, 2.0),
        weights: Mapping[str, float] | None = None,
        where: Path = Path("x"),
        either: int | float = 3,
        anything: object = None,
        section_length_m: float = 1.0,
    ) -> None: ...

    schema = registry.schema_of(factory, name="mine", exclude=frozenset({"section_length_m"}))
    assert schema is not None
    fields = _fields(schema)
    assert list(fields) == [
        "name", "scale", "offset", "steps", "mode", "edges", "weights", "where", "either",
        "anything",
    ]  # fmt: skip
    assert fields["name"].default == "mine"
    assert fields["scale"].default == "???"  # no default: Hydra reports it missing
    assert fields["offset"].type is float and fields["offset"].default == 0.5
    assert fields["steps"].type == Optional[int]  # noqa: UP045
    assert fields["mode"].type is str
    assert fields["edges"].type == list[float] and fields["edges"].default_factory() == [1.0, 2.0]
    assert fields["weights"].type == Optional[dict[str, float]]  # noqa: UP045
    assert fields["where"].type is Path
    assert fields["either"].type is float  # a whole number is a number too
    assert fields["anything"].type is Any
    cfg = OmegaConf.structured(schema)
    assert cfg.offset == 0.5 and OmegaConf.is_missing(cfg, "scale")
    with pytest.raises(ValidationError):
        cfg.offset = "abc"
    with pytest.raises(AttributeError):  # struct: a misspelt key is refused
        cfg.ofset = 1.0


def test_a_factory_taking_kwargs_has_no_schema() -> None:
    def factory(scale: float = 1.0, **options: Any) -> None: ...

    assert registry.schema_of(factory) is None


def test_register_stores_the_schema_in_hydras_config_store() -> None:
    with registry.provider("test-suite"):

        @registry.register("reward", "_test_schema_reward")
        def reward(bonus: float = 2.0, section_length_m: float | None = None) -> None:
            """A test reward."""

    node = ConfigStore.instance().load("schema/reward/_test_schema_reward.yaml").node
    assert dict(node) == {"name": "_test_schema_reward", "bonus": 2.0}  # context left out


def _compose(config: str, *overrides: str) -> Any:
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose(config, list(overrides))


def test_defaults_come_from_the_signature() -> None:
    """The YAML names its schema and nothing else: every value is the signature's default."""
    import inspect

    from macrolab.generation.selectors import KMedoids

    cfg = _compose("generate", "selector=kmedoids")
    signature = inspect.signature(KMedoids)
    for key, value in cfg.selector.items():
        if key != "name":
            assert value == signature.parameters[key].default, key


@dataclasses.dataclass(frozen=True)
class _Parts:
    mass_kg: float = 1150.0
    substeps: int = 2


def test_a_dataclass_default_is_the_mapping_of_its_fields() -> None:
    """A parameters dataclass as a default (a simulator's car) gives the node its fields."""

    def factory(car: _Parts | Mapping[str, Any] | None = _Parts(), laps: int = 1) -> None: ...

    schema = registry.schema_of(factory, title="TestDataclassDefault", home=__name__)
    assert OmegaConf.to_container(OmegaConf.structured(schema)) == {
        "car": {"mass_kg": 1150.0, "substeps": 2},
        "laps": 1,
    }


@pytest.mark.parametrize(
    ("group", "name", "factory"),
    [
        ("simulator", "track_driving", "macrolab.simulators.track_driving.env:TrackDrivingEnv"),
        ("simulator", "pymunk", "macrolab.simulators.pymunk_car:PymunkCarEnv"),
        ("demonstrator", "scripted", "macrolab.demonstrations.demonstrators:ScriptedDemonstrator"),
        ("demonstrator", "keyboard", "macrolab.demonstrations.demonstrators:KeyboardDemonstrator"),
    ],
)
def test_simulator_and_demonstrator_configs_are_their_signatures(group, name, factory) -> None:
    """conf/simulator/* and conf/demonstrator/* name their schema only: each composed value is
    the signature's default (a dataclass default: its fields)."""
    import importlib
    import inspect
    from importlib.resources import files

    import yaml

    text = (files("macrolab.conf") / group / f"{name}.yaml").read_text()
    assert set(yaml.safe_load(text)) == {"defaults"}
    module, _, attribute = factory.partition(":")
    signature = inspect.signature(getattr(importlib.import_module(module), attribute))
    node = OmegaConf.to_container(_compose("config", f"{group}={name}")[group])
    for key, parameter in signature.parameters.items():
        default = parameter.default
        if dataclasses.is_dataclass(default):
            default = dataclasses.asdict(default)
        elif isinstance(default, tuple):
            default = list(default)
        if key == "section" and group == "simulator":
            continue  # the main job's own section (conf/config.yaml)
        assert node[key] == default, key


@pytest.mark.parametrize(
    "overrides",
    [
        ("distance=dtw", "distance.window_ticks=abc"),  # a wrong type
        ("distance.window=3",),  # a misspelt key
        ("k=abc",),  # an app's own key
        ("tracking.enabled=maybe",),  # a shared settings group's
    ],
)
def test_hydra_composition_refuses_what_the_schema_does_not_allow(overrides) -> None:
    with pytest.raises(ConfigCompositionException):
        _compose("generate", *overrides)


def test_training_schema_is_the_training_settings_signature() -> None:
    from macrolab.execution.training import TrainingSettings

    cfg = _compose("train", "library=x")
    assert OmegaConf.to_container(cfg.training) == dataclasses.asdict(TrainingSettings())
    with pytest.raises(ConfigCompositionException):
        _compose("train", "library=x", "training.episodes=many")


def test_help_reads_the_schemas_from_the_cache_a_full_run_wrote(tmp_path, monkeypatch) -> None:
    """``--help`` composes from the cached defaults without importing a component."""
    import subprocess
    import sys

    monkeypatch.setenv("MACROLAB_SCHEMA_CACHE", str(tmp_path / "schemas.json"))
    code = (
        "import sys\nfrom macrolab.apps.generate import main\nsys.argv[1:] = ['--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('numba' in sys.modules, 'macrolab.generation.selectors' in sys.modules)"
    )

    def run() -> list[str]:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=300)  # fmt: skip
        assert done.returncode == 0, done.stderr
        return done.stdout.strip().splitlines()

    cold = run()  # no cache yet: every component imported, the cache written
    assert (tmp_path / "schemas.json").is_file() and cold[-1] == "True True"
    warm = run()
    assert warm[-1] == "False False"
    assert warm[:-1] == cold[:-1]  # the same help, with the signature's defaults
    assert "max_iter" not in "".join(warm) and "progress: true" in "".join(warm)


def test_a_composed_config_pickles_to_a_fresh_process(tmp_path) -> None:
    """Launchers pickle each job's config to their workers: the schema classes are found by
    name there, before anything is registered in the worker."""
    import pickle
    import subprocess
    import sys

    cfg = _compose("train", "library=x", "learner=q_learning")
    (tmp_path / "cfg.pkl").write_bytes(pickle.dumps(cfg))
    code = (
        "import pickle, sys; cfg = pickle.load(open(sys.argv[1], 'rb'))\n"
        "print(cfg.learner.name, cfg.learner.alpha, cfg.training.episodes)"
    )
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path / "cfg.pkl")],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["q_learning", str(cfg.learner.alpha), str(cfg.training.episodes)]
