"""The Primitive Action Collector as one call: record (or load), segment, write the files.

This is the entry point the experiment and ``macrolab-record`` use::

    collected = collect_demonstrations(cfg.simulator, cfg.demonstrator, cfg.segmentation,
                                       seed=cfg.seed, out_dir=run_dir)
    collected.primitives       # macrolab.primitives.Primitives, race ids 0..R-1
    collected.demo             # DemoSet: per-tick logs (paths, progress, lateral, speed)

Files in ``out_dir``: ``demo.csv.gz`` (the demo file, saved after every race), and
``primitives.csv`` (the primitive-action CSV ``macrolab-generate input=...`` reads). Re-running
with the same configs and seed resumes: races already in ``demo.csv.gz`` are kept and only the
missing ones are driven (a finished collection is simply reloaded; asking for more races
extends it, since race ``r`` is the same whatever the total).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from macrolab import registry
from macrolab.config import require_seed, to_container
from macrolab.demonstrations.demofile import DemoSet, load_demo, save_demo
from macrolab.demonstrations.recording import RaceLog, track_length_of
from macrolab.demonstrations.segmentation import SegmentationOptions, segment_races
from macrolab.errors import DataFileError
from macrolab.files import fingerprint
from macrolab.primitive_csv import write_primitive_csv
from macrolab.primitives import Primitives
from macrolab.units import TICK_MS


@runtime_checkable
class CountingDemonstrator(Protocol):
    """A demonstrator that counts its attempts (optional; the built-in ``scripted`` one does):
    ``attempt_counts()`` of the last ``demonstrate`` call, written into the demo file's
    metadata. (Defined here: the demonstrations layer cannot import :mod:`macrolab.protocols`.)"""

    def attempt_counts(self) -> dict[str, int]: ...


DEMO_FILE = "demo.csv.gz"
PRIMITIVE_FILE = "primitives.csv"


@dataclass
class Collected:
    """What :func:`collect_demonstrations` produced."""

    demo: DemoSet | None
    primitives: Primitives
    demo_path: Path | None
    primitives_path: Path
    resumed_races: int = 0

    def section_times(self, start_m: float, end_m: float) -> np.ndarray:
        """The demonstrator's time on every passage through ``start_m .. end_m`` (seconds)."""
        if self.demo is None:
            from macrolab.errors import MacrolabError

            raise MacrolabError("this demonstration has primitives only (no tick logs to time)")
        return self.demo.section_times(start_m, end_m)


def simulator_for_laps(simulator_cfg: Mapping[str, Any], laps: int | None) -> dict[str, Any]:
    """The simulator config set to whole laps from the start line, ``laps`` per episode.

    ``laps=None`` keeps the simulator's own episode (its section, or its laps).
    """
    node = dict(to_container(simulator_cfg))
    if laps is None:
        return node
    if "laps" in node:
        node["laps"] = laps
    for key, value in (("start_m", 0.0), ("end_m", None), ("section", None)):
        if key in node:
            node[key] = value
    return node


ATTEMPT_KEYS: tuple[str, ...] = ("attempts", "discarded_attempts", "off_track_attempts")


def _attempts_of(metadata: Mapping[str, Any], races: int) -> dict[str, int]:
    """The attempt counts an earlier demo file recorded for its ``races`` races."""
    counts = {}
    for key in ATTEMPT_KEYS:
        value = metadata.get(key)
        if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
            counts[key] = value
    if counts and "attempts" not in counts:  # a file from before attempts were counted
        counts["attempts"] = races + counts.get("discarded_attempts", 0)
    return counts


def demo_fingerprint(
    simulator_cfg: Mapping[str, Any], demonstrator_cfg: Mapping[str, Any], seed: int
) -> str:
    """The identity of a demonstration: what a resumed ``demo.csv.gz`` must have been made with.

    The number of races is left out: race r is the same whatever the total, so a longer
    collection extends a shorter one and an interrupted one resumes.
    """
    simulator_node = dict(to_container(simulator_cfg))
    demonstrator_node = dict(to_container(demonstrator_cfg))
    identity = {k: v for k, v in demonstrator_node.items() if k != "races"}
    return fingerprint(simulator_node, identity, seed)


def existing_demo_conflict(
    out_dir: str | Path,
    simulator_cfg: Mapping[str, Any],
    demonstrator_cfg: Mapping[str, Any],
    seed: int,
) -> str | None:
    """Why ``out_dir/demo.csv.gz`` cannot be resumed by this config (None: absent or matching).

    :func:`collect_demonstrations` replaces a demo file it cannot resume; a recording app asks
    this first so that a person's earlier demonstration is never replaced by mistake.
    """
    demo_path = Path(out_dir) / DEMO_FILE
    if not demo_path.exists():
        return None
    try:
        earlier = load_demo(demo_path)
    except DataFileError as error:
        return f"cannot be resumed ({error.problem})"
    if earlier.metadata.get("fingerprint") == demo_fingerprint(
        simulator_cfg, demonstrator_cfg, seed
    ):
        return None
    before = earlier.metadata.get("demonstrator", {})
    name = before.get("name", "?") if isinstance(before, Mapping) else "?"
    return (
        f"holds {len(earlier.races)} race{'s' if len(earlier.races) != 1 else ''} recorded "
        "with other settings "
        f"(demonstrator {name}, seed {earlier.metadata.get('seed')})"
    )


@dataclass
class _Recording:
    """One collection's shared state: the configs, the track the simulator reported, and the
    attempt counts of the races it resumes (what the demonstrator's callbacks need)."""

    simulator_node: dict[str, Any]
    demonstrator_node: dict[str, Any]
    seed: int
    demo_key: str
    demo_path: Path
    demonstrator: Any
    track_info: dict[str, Any] = field(default_factory=dict)
    earlier_attempts: dict[str, int] = field(default_factory=dict)

    def make_env(self, laps: int | None) -> gym.Env:
        """The simulator set to ``laps`` per episode; notes the track it drives."""
        from macrolab.simulators.base import tick_ms_of, track_of  # built: already imported

        env = registry.build("simulator", simulator_for_laps(self.simulator_node, laps))
        track = track_of(env)
        self.track_info["track"] = self.simulator_node.get("track") if track is None else track.name
        self.track_info["track_length_m"] = track_length_of(env)
        self.track_info["dt_ms"] = int(tick_ms_of(env))
        return env

    def metadata(self, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The demo file's metadata: the configs, the track, the seed, plus ``extra``."""
        meta = {
            "simulator": self.simulator_node,
            "track": self.track_info.get("track", self.simulator_node.get("track")),
            "track_length_m": self.track_info.get("track_length_m"),
            "dt_ms": self.track_info.get("dt_ms", TICK_MS),
            "demonstrator": self.demonstrator_node,
            "seed": self.seed,
            "fingerprint": self.demo_key,
        }
        meta.update(dict(extra or {}))
        return meta

    def resumable_races(self) -> list[RaceLog]:
        """The races of a matching earlier demo file (its track and attempt counts kept), or
        none; a damaged leftover is recorded afresh (it is replaced atomically)."""
        try:
            earlier = load_demo(self.demo_path)
        except DataFileError:
            return []
        if earlier.metadata.get("fingerprint") != self.demo_key:
            return []
        self.track_info.update(
            {k: earlier.metadata.get(k) for k in ("track", "track_length_m", "dt_ms")}
        )
        self.earlier_attempts = _attempts_of(earlier.metadata, len(earlier.races))
        return earlier.races

    def attempts_so_far(self) -> dict[str, int]:
        """The resumed races' attempt counts plus this call's (a cached demonstration keeps the
        counts it was recorded with)."""
        if not isinstance(self.demonstrator, CountingDemonstrator):
            return {}
        live = self.demonstrator.attempt_counts()
        return {key: self.earlier_attempts.get(key, 0) + value for key, value in live.items()}

    def save_so_far(self, races: list[RaceLog]) -> None:
        """Write the races driven so far (the demonstrator calls this after every race)."""
        save_demo(DemoSet(races, self.metadata(self.attempts_so_far())), self.demo_path)

    def finish(
        self, demo: DemoSet, options: SegmentationOptions
    ) -> tuple[DemoSet, Primitives, Path]:
        """Save the demonstration with its final metadata, reload it, segment it."""
        if self.demonstrator_node.get("name") in ("file", "telemetry"):
            kept = {"demonstrator": self.demonstrator_node, "fingerprint": self.demo_key}
            meta = {**demo.metadata, **kept}
        else:
            meta = self.metadata({**demo.metadata, **self.attempts_so_far()})
        demo = DemoSet(demo.races, meta)
        if not demo.races:
            raise DataFileError(self.demo_path, "the demonstration holds no finished race")
        written_demo = save_demo(demo, self.demo_path)
        # what is on disk (6 decimals), so a fresh recording and a resumed or cached one give
        # the same primitives and the same demonstrator metrics, to the bit
        demo = load_demo(written_demo)
        return demo, segment_races(demo.races, options), written_demo


def collect_demonstrations(
    simulator_cfg: Mapping[str, Any],
    demonstrator_cfg: Mapping[str, Any],
    segmentation_cfg: Mapping[str, Any] | None,
    seed: int,
    out_dir: str | Path,
    *,
    progress: bool = True,
    resume: bool = True,
) -> Collected:
    """Record the configured races, segment them into primitives, write the demo and CSV.

    Args:
        simulator_cfg: the ``simulator`` config node (``name`` plus parameters).
        demonstrator_cfg: the ``demonstrator`` config node.
        segmentation_cfg: the ``segmentation`` config node (None: the defaults).
        seed: the demonstration's seed; same configs and seed give the same files.
        out_dir: folder for ``demo.csv.gz`` and ``primitives.csv`` (created).
        progress: show a progress bar while driving.
        resume: keep races of a matching earlier ``demo.csv.gz`` in ``out_dir``.

    Raises:
        ConfigError, DataFileError: a bad config or input file, before any work where possible.
    """
    require_seed(seed)
    simulator_node = dict(to_container(simulator_cfg))
    demonstrator_node = dict(to_container(demonstrator_cfg))
    segmentation_node = dict(to_container(segmentation_cfg)) if segmentation_cfg is not None else {}
    options = SegmentationOptions.from_config(segmentation_node)
    demonstrator = registry.build("demonstrator", demonstrator_node)
    out = Path(out_dir)
    recording = _Recording(
        simulator_node,
        demonstrator_node,
        seed,
        demo_fingerprint(simulator_node, demonstrator_node, seed),
        out / DEMO_FILE,
        demonstrator,
    )
    previous = recording.resumable_races() if resume and recording.demo_path.exists() else []
    result = demonstrator.demonstrate(
        recording.make_env,
        seed=seed,
        previous=previous,
        on_race=recording.save_so_far,
        progress=progress,
    )
    if isinstance(result, Primitives):
        demo, primitives, written_demo = None, result, None
    else:
        demo, primitives, written_demo = recording.finish(result, options)
    primitives_path = out / PRIMITIVE_FILE
    write_primitive_csv(primitives_path, primitives)
    return Collected(demo, primitives, written_demo, primitives_path, resumed_races=len(previous))
