"""The Macro-Action Generation Stage in one call: primitives in, a macro library out.

``macrolab-generate`` wraps this with files and a summary; the experiment calls it directly for
the PbD arm. Components come from their config nodes (``{"name": "diff"}``,
``{"name": "maximin"}``), so plugins work here exactly as on the command line.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from macrolab import __version__, registry
from macrolab.config import check_selection_resources
from macrolab.errors import ConfigError, MacrolabError
from macrolab.generation.candidates import Candidates, generate_candidates
from macrolab.generation.library import MacroLibrary
from macrolab.generation.selectors import check_k
from macrolab.primitives import Primitives

#: The named ways of scaling movements before the distance compares candidates.
MOVEMENT_SCALES = ("none", "demonstrated_range", "demonstrated_std")


def movement_divisors(primitives: Primitives, how: str | Mapping[str, float] | None) -> np.ndarray:
    """Per-movement divisors applied to the movements before the distance compares candidates.

    ``none``: the literal normalised units (the paper). ``demonstrated_range``: each movement
    divided by the largest magnitude the demonstration used, so each spans its full range as on
    the paper's device, whose whole wheel range its driver used (a driver whose wheel inputs are
    small would otherwise have them swamped by the pedals, and Maximin would pick macros that
    do not steer). ``demonstrated_std``: divided by the standard deviation. A mapping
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
    distance_cfg, selector_cfg = dict(distance), dict(selector)
    check_components(distance_cfg, selector_cfg)
    built_distance = registry.build("distance", distance_cfg)
    built_selector = registry.build("selector", selector_cfg)
    divisors = movement_divisors(primitives, movement_scale)
    compared = scaled(primitives, divisors)
    seconds: dict[str, float] = {}

    started = time.perf_counter()
    candidates = generate_candidates(primitives, eps_duration_ms)
    seconds["candidates"] = time.perf_counter() - started
    if len(candidates) == 0:
        raise MacrolabError(
            f"no candidates: every primitive is longer than eps_duration_ms={eps_duration_ms:g}"
        )
    check_k(k, len(candidates))
    check_selection_resources(
        k, len(candidates), int((candidates.stop - candidates.start).sum()), eps_duration_ms
    )
    _check_plugins(
        distance_cfg, selector_cfg, built_distance, built_selector, compared, candidates, k
    )

    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    indices = checked_selection(
        built_selector.select(compared, candidates, built_distance, k, rng),
        k,
        len(candidates),
        where=f"selector {selector_cfg['name']!r}",
    )
    seconds["select"] = time.perf_counter() - started

    metadata: dict[str, Any] = {
        "generator": f"macrolab {__version__}",
        "source": source,
        "k": k,
        "eps_duration_ms": eps_duration_ms,
        "seed": seed,
        "distance": distance_cfg,
        "selector": selector_cfg,
        "n_primitives": len(primitives),
        "n_races": primitives.n_races,
        "n_candidates": len(candidates),
        "movement_scale": dict(zip(primitives.movement_names, divisors.tolist(), strict=True)),
    }
    extra = getattr(built_selector, "last_info", None)
    if extra:
        metadata["selector_info"] = {
            key: value for key, value in extra.items() if not key.endswith("_s")
        }
    library = MacroLibrary.from_candidates(
        primitives,
        candidates,
        indices,
        selector=str(selector_cfg["name"]),
        distance=str(distance_cfg["name"]),
        source=source,
        metadata=metadata,
    )
    return GenerationResult(library, candidates, indices, seconds)
