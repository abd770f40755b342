"""The Macro-Action Generation Stage in one call: primitives in, a macro library out.

``macrolab-generate`` wraps this with files and a summary; the experiment calls it directly for
the PbD arm. Components come from their config nodes (``{"name": "diff"}``,
``{"name": "maximin"}``), so plugins work here exactly as on the command line.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macrolab import __version__, registry
from macrolab.config import check_selection_resources
from macrolab.errors import ConfigError, MacrolabError
from macrolab.files import atomic_write_text, file_lock, fingerprint, jsonable
from macrolab.generation.candidates import Candidates, generate_candidates
from macrolab.generation.library import MacroLibrary
from macrolab.generation.selectors import check_k
from macrolab.primitives import Primitives
from macrolab.protocols import InformingSelector, SeededSelector
from macrolab.units import DEVICE_QUANTUM

#: The named ways of scaling movements before the distance compares candidates.
MOVEMENT_SCALES = ("none", "device", "demonstrated_range", "demonstrated_std")


def movement_divisors(primitives: Primitives, how: str | Mapping[str, float] | None) -> np.ndarray:
    """Per-movement divisors applied to the movements before the distance compares candidates.

    ``none``: normalised units (wheel -1..1, pedals 0..1). ``device``: the paper's device units
    (wheel 40..60 over full lock, pedals 50..100; :data:`macrolab.units.DEVICE_QUANTUM`), i.e.
    the wheel weighs 0.4 of a pedal's span; the zero padding of Eq. 4 still means "no input"
    (our reading: padding with raw device readings would count a centred wheel as 50 per tick).
    ``demonstrated_range``: each movement divided by the largest magnitude the demonstration
    used, so each spans -1..1 or 0..1 (the wheel gets twice a pedal's span: our rescaling, not
    the paper's; a driver whose wheel inputs are small would otherwise have them swamped by the
    pedals, and Maximin would pick macros that do not steer). ``demonstrated_std``: divided by
    the standard deviation. A mapping
    ``{steer: 0.16, ...}`` gives divisors directly (each > 0; others 1). A movement never
    demonstrated (a zero range or deviation) keeps divisor 1.
    """
    names = tuple(primitives.movement_names)
    values = np.asarray(primitives.movements, dtype=np.float64)
    if isinstance(how, Mapping):
        unknown = set(how) - set(names)
        if unknown:
            raise ConfigError(
                f"movement_scale: unknown movements {sorted(unknown)}; movements: {list(names)}"
            )
        for name, divisor in how.items():
            if (
                isinstance(divisor, bool)
                or not isinstance(divisor, (int, float))
                or not np.isfinite(divisor)
                or divisor <= 0
            ):
                raise ConfigError(
                    f"movement_scale.{name} must be a finite number > 0 (the divisor of "
                    f"{name}), got {divisor!r}"
                )
        scale = np.array([float(how.get(name, 1.0)) for name in names])
    elif how in (None, "none"):
        scale = np.ones(len(names))
    elif how == "device":
        if set(names) != set(DEVICE_QUANTUM):
            raise ConfigError(
                f"movement_scale: device needs the driving movements {sorted(DEVICE_QUANTUM)}, "
                f"got {list(names)}"
            )
        scale = np.array([DEVICE_QUANTUM[name] for name in names])
    elif how == "demonstrated_range":
        scale = np.abs(values).max(axis=0) if len(values) else np.ones(len(names))
    elif how == "demonstrated_std":
        scale = values.std(axis=0) if len(values) else np.ones(len(names))
    else:
        raise ConfigError(
            f"movement_scale must be one of {', '.join(MOVEMENT_SCALES)} or a mapping, got {how!r}"
        )
    if not np.all(np.isfinite(scale)) or np.any(scale < 0):
        raise ConfigError(f"movement_scale: divisors must be finite and >= 0, got {scale.tolist()}")
    return np.where(scale > 0, scale, 1.0)


def scaled(primitives: Primitives, scale: np.ndarray) -> Primitives:
    """``primitives`` with each movement divided by its divisor (the same object if all 1)."""
    if np.all(scale == 1.0):
        return primitives
    return Primitives(
        primitives.movement_names,
        (primitives.movements / scale.astype(np.float32)).astype(np.float32),
        primitives.duration_ms,
        primitives.race,
    )


@dataclass
class GenerationResult:
    """What the stage produced, and how long each phase took (seconds)."""

    library: MacroLibrary
    candidates: Candidates
    indices: np.ndarray
    seconds: dict[str, float] = field(default_factory=dict)
    cached: bool = False  # the selection was read from cached_library's cache


def check_components(distance: Mapping[str, Any], selector: Mapping[str, Any]) -> None:
    """Check both config nodes against their components (one line on a bad key or name)."""
    registry.check_config("distance", distance)
    registry.check_config("selector", selector)


def _check_plugins(
    distance_cfg: Mapping[str, Any],
    selector_cfg: Mapping[str, Any],
    distance: Any,
    selector: Any,
    primitives: Primitives,
    candidates: Candidates,
    k: int,
) -> None:
    """Conformance checks of a plugin distance or selector on (a few of) the real candidates,
    so a broken plugin stops in one line before the selection runs."""
    from macrolab.protocols import check_distance, check_selector, plugin_checked

    if registry.is_plugin("distance", str(distance_cfg["name"])) and len(candidates) >= 2:
        plugin_checked(
            "distance",
            str(distance_cfg["name"]),
            lambda: check_distance(distance, primitives, candidates, rows=3),
        )
    if registry.is_plugin("selector", str(selector_cfg["name"])):
        few = candidates.subset(np.arange(min(len(candidates), 100)))
        plugin_checked(
            "selector",
            str(selector_cfg["name"]),
            lambda: check_selector(selector, primitives, few, distance, min(k, 5, len(few))),
        )


def checked_selection(selection: Any, k: int, n_candidates: int, *, where: str) -> np.ndarray:
    """A selector's answer as int64[k]: k distinct whole indices into the candidates.

    A plugin selector that returns something else stops the run here, in one line, before a
    library of wrong or repeated macros is written.
    """
    array = np.asarray(selection)
    if array.shape != (k,) or not np.issubdtype(array.dtype, np.integer):
        raise MacrolabError(
            f"{where} returned {array.dtype}{list(array.shape)}; expected {k} whole candidate "
            "indices (int64[k])"
        )
    if array.min() < 0 or array.max() >= n_candidates:
        raise MacrolabError(
            f"{where} returned index {int(array.min() if array.min() < 0 else array.max())}; "
            f"candidates are numbered 0..{n_candidates - 1}"
        )
    if len(np.unique(array)) != k:
        raise MacrolabError(
            f"{where} returned {len(np.unique(array))} distinct candidates of {k}; "
            "a library needs k different macros"
        )
    return array.astype(np.int64)


def generate_library(
    primitives: Primitives,
    *,
    k: int,
    eps_duration_ms: float,
    distance: Mapping[str, Any],
    selector: Mapping[str, Any],
    seed: int = 0,
    source: str | None = None,
    movement_scale: str | Mapping[str, float] | None = "none",
) -> GenerationResult:
    """Candidates (Eq. 2), then K of them chosen by ``selector`` over ``distance``.

    Args:
        primitives: the demonstration's primitive actions.
        k: eps_Macro-Action, how many macros.
        eps_duration_ms: eps_Duration, the longest candidate in ms.
        distance: the distance's config node (``name`` plus parameters).
        selector: the selector's config node.
        seed: seeds the selector's ``numpy.random.Generator`` (maximin does not use it).
        source: recorded in each macro's provenance (e.g. the CSV path).
        movement_scale: how movements are scaled for the distance only (see
            :func:`movement_divisors`); the macros keep the demonstrated values.
    """
    request = _Request(primitives, k, eps_duration_ms, dict(distance), dict(selector), seed,
                       movement_scale)  # fmt: skip
    return _result(request, _select(request), source)


@dataclass(frozen=True)
class _Request:
    """What a selection depends on (generate_library's arguments but ``source``)."""

    primitives: Primitives
    k: int
    eps_duration_ms: float
    distance: dict[str, Any]
    selector: dict[str, Any]
    seed: int
    movement_scale: str | Mapping[str, float] | None


@dataclass
class _Selection:
    """A selection's outcome: what the library is built from."""

    candidates: Candidates
    indices: np.ndarray
    divisors: np.ndarray
    info: dict[str, Any]
    seconds: dict[str, float]


def _select(request: _Request) -> _Selection:
    """Check the components, generate the candidates, run the selector (timed)."""
    check_components(request.distance, request.selector)
    built_distance = registry.build("distance", request.distance)
    built_selector = registry.build("selector", request.selector)
    divisors = movement_divisors(request.primitives, request.movement_scale)
    compared = scaled(request.primitives, divisors)
    k, eps_duration_ms = request.k, request.eps_duration_ms
    seconds: dict[str, float] = {}

    started = time.perf_counter()
    candidates = generate_candidates(request.primitives, eps_duration_ms)
    seconds["candidates"] = time.perf_counter() - started
    if len(candidates) == 0:
        raise MacrolabError(
            f"no candidates: every primitive is longer than eps_duration_ms={eps_duration_ms:g}"
        )
    check_k(k, len(candidates))
    check_selection_resources(
        k, len(candidates), int((candidates.stop - candidates.start).sum()), eps_duration_ms
    )
    _check_plugins(request.distance, request.selector, built_distance, built_selector, compared,
                   candidates, k)  # fmt: skip

    started = time.perf_counter()
    rng = np.random.default_rng(request.seed)
    indices = checked_selection(
        built_selector.select(compared, candidates, built_distance, k, rng),
        k,
        len(candidates),
        where=f"selector {request.selector['name']!r}",
    )
    seconds["select"] = time.perf_counter() - started
    informing = isinstance(built_selector, InformingSelector)
    extra = (built_selector.last_info if informing else None) or {}
    info = {key: value for key, value in extra.items() if not key.endswith("_s")}
    return _Selection(candidates, indices, divisors, info, seconds)


def _result(request: _Request, selection: _Selection, source: str | None) -> GenerationResult:
    """The library of a selection, with the metadata that makes it reproducible."""
    primitives = request.primitives
    metadata: dict[str, Any] = {
        "generator": f"macrolab {__version__}",
        "source": source,
        "k": request.k,
        "eps_duration_ms": request.eps_duration_ms,
        "seed": request.seed,
        "distance": request.distance,
        "selector": request.selector,
        "n_primitives": len(primitives),
        "n_races": primitives.n_races,
        "n_candidates": len(selection.candidates),
        "movement_scale": dict(
            zip(primitives.movement_names, selection.divisors.tolist(), strict=True)
        ),
    }
    if selection.info:
        metadata["selector_info"] = selection.info
    library = MacroLibrary.from_candidates(
        primitives,
        selection.candidates,
        selection.indices,
        selector=str(request.selector["name"]),
        distance=str(request.distance["name"]),
        source=source,
        metadata=metadata,
    )
    return GenerationResult(library, selection.candidates, selection.indices, selection.seconds)


#: The cache's folder under ``cache_dir`` and the format name of its entries.
LIBRARY_CACHE = "macro_libraries"
SELECTION_FORMAT = "macrolab-selection"


def library_key(
    primitives: Primitives,
    *,
    k: int,
    eps_duration_ms: float,
    distance: Mapping[str, Any],
    selector: Mapping[str, Any],
    seed: int = 0,
    movement_scale: str | Mapping[str, float] | None = "none",
) -> str:
    """The fingerprint of everything a selection depends on: the primitives' arrays, ``k``,
    eps_Duration, both components' config nodes, the movement scale, macrolab's version, and
    the seed only for a selector that draws from it (not ``maximin``: every seed of an arm
    shares one library)."""
    check_components(dict(distance), dict(selector))
    built = registry.build("selector", dict(selector))
    uses_rng = built.uses_rng if isinstance(built, SeededSelector) else True
    return fingerprint(
        SELECTION_FORMAT, __version__, list(primitives.movement_names),
        np.ascontiguousarray(primitives.movements), np.ascontiguousarray(primitives.duration_ms),
        np.ascontiguousarray(primitives.race), k, float(eps_duration_ms), dict(distance),
        {key: value for key, value in selector.items() if key != "progress"},
        seed if uses_rng else None, movement_scale,
    )  # fmt: skip


def cached_library(
    primitives: Primitives,
    cache_dir: str | os.PathLike[str],
    *,
    k: int,
    eps_duration_ms: float,
    distance: Mapping[str, Any],
    selector: Mapping[str, Any],
    seed: int = 0,
    source: str | None = None,
    movement_scale: str | Mapping[str, float] | None = "none",
) -> GenerationResult:
    """:func:`generate_library`, with the selection made once per distinct input.

    The selection (candidate indices and the selector's info) is stored in
    ``cache_dir/macro_libraries/<library_key>.json``, written once under a file lock and then
    only read: every job with the same inputs (every seed of a Maximin arm) gets the same
    library, equal to what :func:`generate_library` returns for its own seed and source.
    ``result.cached`` says whether the selection was read.
    """
    request = _Request(primitives, k, eps_duration_ms, dict(distance), dict(selector), seed,
                       movement_scale)  # fmt: skip
    key = library_key(primitives, k=k, eps_duration_ms=eps_duration_ms, distance=distance,
                      selector=selector, seed=seed, movement_scale=movement_scale)  # fmt: skip
    folder = Path(cache_dir) / LIBRARY_CACHE
    path = folder / f"{key}.json"
    selection = _read_selection(path, request)
    if selection is None:
        with file_lock(folder / f"{key}.lock"):
            selection = _read_selection(path, request)
            if selection is None:
                selection = _select(request)
                entry = {"format": SELECTION_FORMAT, "key": key,
                         "n_candidates": len(selection.candidates),
                         "indices": selection.indices.tolist(), "info": selection.info}  # fmt: skip
                atomic_write_text(path, json.dumps(jsonable(entry)) + "\n")
                return _result(request, selection, source)
    result = _result(request, selection, source)
    result.cached = True
    return result


def _read_selection(path: Path, request: _Request) -> _Selection | None:
    """A stored selection, or None when there is none (or it does not fit these inputs)."""
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    started = time.perf_counter()
    candidates = generate_candidates(request.primitives, request.eps_duration_ms)
    seconds = {"candidates": time.perf_counter() - started, "select": 0.0}
    if (
        not isinstance(entry, dict)
        or entry.get("format") != SELECTION_FORMAT
        or entry.get("n_candidates") != len(candidates)
    ):
        return None
    try:
        indices = checked_selection(entry.get("indices"), request.k, len(candidates),
                                    where=f"cache entry {path}")  # fmt: skip
    except (MacrolabError, TypeError, ValueError):
        return None
    divisors = movement_divisors(request.primitives, request.movement_scale)
    return _Selection(candidates, indices, divisors, dict(entry.get("info") or {}), seconds)
