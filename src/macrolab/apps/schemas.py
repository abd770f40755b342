"""The apps' structured-config schemas, stored in Hydra's ConfigStore before any composition.

Every config node has one: a component's is made from its signature when it registers
(:func:`macrolab.registry.schema_of`, ``schema/<kind>/<name>``), the shared settings' here
(``schema/settings/<group>``) and each app's own top-level keys here too
(``schema/app/<config name>``). A config file names its schema first in its defaults list and
holds only the values it changes, so a misspelt key or a value of the wrong type fails in
Hydra's own composition, and every default has one source: the signature or the dataclass.
:func:`store_schemas` (called by ``macrolab.conf`` when Hydra imports it) fills the store.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

#: Where the app and settings schemas go in the ConfigStore (with ``schema/<kind>/<name>``).
APP_GROUP = "schema/app"
SETTINGS_GROUP = "schema/settings"


@dataclass
class TrackingSchema:
    """``tracking``: MLflow or none (``conf/tracking/*.yaml`` set ``enabled`` and ``uri``).

    ``artifact_root`` None puts artifacts beside the database (or where the server says);
    ``video`` films the final greedy evaluation (needs ``.[video]``); ``system_metrics`` logs
    MLflow's system/* metrics where psutil is installed."""

    enabled: bool = True
    uri: str = ""
    experiment: str = "quickstart"
    artifact_root: str | None = None
    video: bool = False
    system_metrics: bool = True


@dataclass
class PathsSchema:
    """``paths``: where a job reads and writes (``conf/paths/default.yaml`` sets every one)."""

    root_dir: str = MISSING
    outputs_dir: str = MISSING
    cache_dir: str = MISSING
    output_dir: str = MISSING


@dataclass
class BeamSearchSchema:
    """``evaluation.beam_search``: the searches over macro sequences (see ``config.yaml``)."""

    enabled: bool = True
    width: int = 40
    ghost_mps: Any = field(default_factory=lambda: [20.0, 25.0, 30.0])  # a pace or a list
    cell: list[float] | None = field(default_factory=lambda: [8.0, 4.0, 4.0])


@dataclass
class EvaluationSchema:
    """``evaluation``: steering reversals count sign changes beyond ``zigzag_deadband``
    (normalised wheel); ``fig6_zoom`` zooms Fig. 6 to the section."""

    zigzag_deadband: float = 0.05
    fig6_zoom: bool = True
    beam_search: BeamSearchSchema = field(default_factory=BeamSearchSchema)


@dataclass
class MainSchema:
    """The main job's top level (``conf/config.yaml``): the keys and their types; the values
    are the YAML's (the app's one source), each group is typed by its own schema."""

    description: str = MISSING
    seed: int = MISSING
    demo_seed: int = MISSING
    k: int = MISSING
    eps_duration_ms: float = MISSING
    arm: str = MISSING
    evaluation: EvaluationSchema = field(default_factory=EvaluationSchema)
    paths: Any = None
    tracking: Any = None
    simulator: Any = None
    demonstrator: Any = None
    segmentation: Any = None
    distance: Any = None
    selector: Any = None
    discretiser: Any = None
    reward: Any = None
    learner: Any = None
    training: Any = None
    macros: Any = None


@dataclass
class GenerateSchema:
    """``macrolab-generate``'s top level (``conf/generate.yaml`` documents each key)."""

    input: str | None = MISSING
    movement_names: list[str] = MISSING
    output: str | None = MISSING
    k: int = MISSING
    eps_duration_ms: float = MISSING
    seed: int = MISSING
    movement_scale: Any = MISSING
    library_file: Any = MISSING
    figure_file: Any = MISSING
    figure_max_macros: int | None = MISSING
    distance: Any = None
    selector: Any = None
    paths: Any = None
    tracking: Any = None


@dataclass
class TrainSchema:
    """``macrolab-train``'s top level (``conf/train.yaml``)."""

    library: str = MISSING
    seed: int = MISSING
    output: str | None = MISSING
    simulator: Any = None
    discretiser: Any = None
    reward: Any = None
    learner: Any = None
    training: Any = None
    paths: Any = None
    tracking: Any = None


@dataclass
class RecordSchema:
    """``macrolab-record``'s top level (``conf/record.yaml``)."""

    seed: int = MISSING
    output: str | None = MISSING
    resume: bool = MISSING
    figures: bool = MISSING
    eps_duration_ms: float = MISSING
    simulator: Any = None
    demonstrator: Any = None
    segmentation: Any = None


APP_SCHEMAS: dict[str, type] = {
    "main": MainSchema,
    "generate": GenerateSchema,
    "train": TrainSchema,
    "record": RecordSchema,
}


def top_level_keys(app: str) -> tuple[str, ...]:
    """The top-level keys of ``app``'s config (``main``, ``generate``, ``train``, ``record``)."""
    return tuple(f.name for f in dataclasses.fields(APP_SCHEMAS[app]))


def store_schemas() -> None:
    """Fill Hydra's ConfigStore: every component's schema (by loading the registries, plugins
    included), the training settings' (from ``TrainingSettings``), the shared settings' and the
    apps'. Idempotent; Hydra composes from it through its ``structured://`` source."""
    from hydra.core.config_store import ConfigStore

    from macrolab import registry
    from macrolab.execution.training import TrainingSettings

    registry.load_plugins()  # each registration stores its component's schema
    store = ConfigStore.instance()
    training = registry.schema_of(TrainingSettings, title="Training")
    store.store(group=SETTINGS_GROUP, name="training", node=training)
    store.store(group=SETTINGS_GROUP, name="tracking", node=TrackingSchema)
    store.store(group=SETTINGS_GROUP, name="paths", node=PathsSchema)
    for name, schema in APP_SCHEMAS.items():
        store.store(group=APP_GROUP, name=name, node=schema)
