"""Checks on composed configs, run before any work so a user mistake costs nothing.

Hydra composes against the schemas (the dataclasses below for the apps' own keys and the shared
settings; a component's from its signature, :func:`macrolab.registry.schema_of`), so a misspelt
key or a value of the wrong type never reaches these helpers from the command line; they check
what a type cannot say (ranges, files) and settings made without Hydra. Each raises
:class:`~macrolab.errors.ConfigError` with one line naming the key (in dotted form, as a user
would override it) and what was expected.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError, MissingMandatoryValue

from macrolab.errors import ConfigError


def to_container(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """Resolve a config into plain containers; a missing value or a bad interpolation is one line."""
    if not isinstance(cfg, DictConfig):
        return dict(cfg)
    try:
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    except MissingMandatoryValue as error:
        key = getattr(error, "full_key", None) or str(error)
        raise ConfigError(
            f"missing required value {key!r} (set it on the command line: {key}=...)"
        ) from None
    except InterpolationResolutionError as error:
        key = getattr(error, "full_key", None) or "?"
        reason = " ".join(str(error).splitlines()[0].split())
        raise ConfigError(f"{key}: cannot resolve its interpolation: {reason}") from None


def require_keys(cfg: Mapping[str, Any], allowed: Iterable[str], *, where: str = "") -> None:
    """Reject keys outside ``allowed`` (a misspelt key in a user's YAML is not silently ignored)."""
    allowed = set(allowed)
    prefix = f"{where}." if where else ""
    for key in cfg:
        if key not in allowed:
            raise ConfigError(
                f"unknown key {prefix}{key!r}; expected one of: {', '.join(sorted(allowed))}"
            )


def require_seed(seed: Any, *, key: str = "seed") -> int:
    """``seed`` as a whole number >= 0 (booleans refused), or a one-line ConfigError."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{key} must be a whole number >= 0, got {seed!r}")
    return seed


def positive_int(cfg: Mapping[str, Any], key: str, *, where: str = "") -> int:
    """The value at ``key`` as an int > 0."""
    value = _get(cfg, key, where)
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(f"{_name(where, key)} must be a whole number > 0, got {value!r}")
    return value


def is_number(value: Any) -> bool:
    """An int or a float, not a bool (``True`` is an int to Python, never a number here)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def non_negative_number(cfg: Mapping[str, Any], key: str, *, where: str = "") -> float:
    """The value at ``key`` as a float >= 0."""
    value = _get(cfg, key, where)
    if not is_number(value) or not value >= 0:
        raise ConfigError(f"{_name(where, key)} must be a number >= 0, got {value!r}")
    return float(value)


def positive_number(cfg: Mapping[str, Any], key: str, *, where: str = "") -> float:
    """The value at ``key`` as a float > 0."""
    value = _get(cfg, key, where)
    if not is_number(value) or not value > 0:
        raise ConfigError(f"{_name(where, key)} must be a number > 0, got {value!r}")
    return float(value)


def _get(cfg: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in cfg:
        raise ConfigError(f"missing required key {_name(where, key)!r}")
    return cfg[key]


def _name(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


# -- schemas: the apps' top-level keys and the shared settings ---------------------------------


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
    output_dir: str | None = MISSING  # ${hydra:runtime.output_dir}: None in a composed config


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
    callbacks: Any = None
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
    callbacks: Any = None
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


def schema_keys(schema: type) -> tuple[str, ...]:
    """The keys of a schema dataclass (for settings made without Hydra, e.g. in tests)."""
    return tuple(f.name for f in dataclasses.fields(schema))


# -- resource guards: a run that cannot fit the machine stops before it allocates -------------

#: set to 1 to run past the resource guards (their estimates are rough, on purpose cautious)
SKIP_RESOURCE_CHECK_ENV = "MACROLAB_SKIP_RESOURCE_CHECK"
#: a run estimated to take longer than this is refused (a value off by orders of magnitude)
MAX_ESTIMATED_S = 24 * 3600.0
#: of the memory the machine has free, the share a run may plan to use
MEMORY_SHARE = 0.8


def available_memory_bytes() -> int:
    """The memory this machine has free now (``MemAvailable``; all of it where unknown)."""
    import os

    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 2**62


def _bytes_text(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:,.1f} {unit}"
    return f"{n:,.0f} bytes"


def _duration_text(seconds: float) -> str:
    for unit, size in (("years", 365 * 86400.0), ("days", 86400.0), ("h", 3600.0)):
        if seconds >= size:
            return f"{seconds / size:,.1f} {unit}"
    return f"{seconds / 60:,.1f} min"


def check_resources(what: str, *, memory_bytes: float = 0.0, seconds: float = 0.0) -> None:
    """Refuse ``what`` in one line if it needs more memory than the machine has free, or more
    time than :data:`MAX_ESTIMATED_S`, by the caller's estimate; ``MACROLAB_SKIP_RESOURCE_CHECK=1``
    runs it anyway. Estimates are lower bounds, so what is refused would not have worked."""
    import os

    if os.environ.get(SKIP_RESOURCE_CHECK_ENV) == "1":
        return
    free = available_memory_bytes()
    hint = f"(set {SKIP_RESOURCE_CHECK_ENV}=1 to run anyway)"
    if memory_bytes > MEMORY_SHARE * free:
        raise ConfigError(
            f"{what} needs about {_bytes_text(memory_bytes)} of memory; this machine has "
            f"{_bytes_text(free)} free {hint}"
        )
    if seconds > MAX_ESTIMATED_S:
        raise ConfigError(
            f"{what} would take at least about {_duration_text(seconds)} here (more than "
            f"{MAX_ESTIMATED_S / 3600:g} h) {hint}"
        )


#: lower bounds of the cost of one training episode: its curves row (plus 8 bytes per macro)
#: and its time (the compiled path runs an 8,000-episode main job in about a minute)
EPISODE_BYTES, EPISODE_MIN_S = 64, 1e-4


def check_training_resources(
    episodes: int, n_macros: int | None = None, n_states: int | None = None
) -> None:
    """The training run's curves (one row per episode) and Q-table, before they are made."""
    parts = [f"{n_macros:,} macros" if n_macros else "", f"{n_states:,} states" if n_states else ""]
    known = " and ".join(part for part in parts if part)
    macros, states = n_macros or 1, n_states or 1
    check_resources(
        f"training.episodes={episodes:,}" + (f" with {known}" if known else ""),
        memory_bytes=episodes * (EPISODE_BYTES + 8.0 * macros) + 16.0 * states * macros,
        seconds=episodes * EPISODE_MIN_S,
    )


#: a lower bound of the time per candidate primitive per selected macro (Maximin over Diff,
#: compiled, early abandoning): measured 8e-8 s on a loaded 2-core box (eps_duration_ms=1e9 over
#: 10 scripted races, 5,726 primitives: 25 s per macro), so 1e-8 s errs on the side of running
PRIMITIVE_COMPARISON_MIN_S = 1e-8


def check_selection_resources(
    k: int, n_candidates: int, total_primitives: int, eps_duration_ms: float
) -> None:
    """Selecting ``k`` of the candidates (at least ``k`` passes over all their primitives)."""
    check_resources(
        f"selecting k={k:,} of {n_candidates:,} candidates (eps_duration_ms={eps_duration_ms:g}, "
        f"{total_primitives:,} primitives in all)",
        memory_bytes=16.0 * n_candidates,
        seconds=k * total_primitives * PRIMITIVE_COMPARISON_MIN_S,
    )
