"""Summary statistics of a demonstration: what the paper reports about its human driving."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from macrolab.demonstrations.demofile import DemoSet
from macrolab.primitives import Primitives


@dataclass(frozen=True)
class DemoStatistics:
    """Per-race counts and the whole demonstration's lap times and holds."""

    races: int
    laps_completed: int
    lap_times_s: list[list[float]]
    primitives_per_race: list[int]
    median_hold_ms: float
    hold_quartiles_ms: tuple[float, float]
    pedal_alternations_per_race: list[int]
    alternations_per_lap: float
    candidates_per_race: list[int]
    eps_duration_ms: float
    attempts: dict[str, int] | None = None

    def lines(self) -> list[str]:
        """A one-screen summary."""
        laps = [t for race in self.lap_times_s for t in race]
        out = [
            f"races: {self.races}, laps completed: {self.laps_completed}"
            + (f", {attempts_line(self.attempts)}" if self.attempts else ""),
        ]
        if laps:
            out.append(
                f"lap times: best {min(laps):.2f} s, median {np.median(laps):.2f} s, "
                f"worst {max(laps):.2f} s"
            )
            out.append(
                "  per race: "
                + "; ".join(" ".join(f"{t:.2f}" for t in race) for race in self.lap_times_s)
            )
        out += [
            f"primitives per race: {self.primitives_per_race} (total {sum(self.primitives_per_race)})",
            f"hold durations: median {self.median_hold_ms:.0f} ms "
            f"(quartiles {self.hold_quartiles_ms[0]:.0f}-{self.hold_quartiles_ms[1]:.0f} ms)",
            f"accelerator/brake alternations per race: {self.pedal_alternations_per_race} "
            f"({self.alternations_per_lap:.1f} per lap)",
            f"macro candidates per race at eps_duration_ms={self.eps_duration_ms:g}: "
            f"{self.candidates_per_race} (the paper: 2,034 from one race)",
        ]
        return out


def attempts_line(counts: dict[str, int]) -> str:
    """``discarded attempts: 2 of 12 (2 off the track)``."""
    return (
        f"discarded attempts: {counts.get('discarded_attempts', 0)} of "
        f"{counts.get('attempts', '?')} ({counts.get('off_track_attempts', 0)} off the track)"
    )


def attempt_metrics(demo: DemoSet | None) -> dict[str, float]:
    """``demo/discarded_attempts`` and ``demo/off_track_rate`` (off-track attempts / attempts)
    of a scripted demonstration; empty for one that does not count its attempts."""
    meta = demo.metadata if demo is not None else {}
    if "discarded_attempts" not in meta:
        return {}
    attempts = float(meta.get("attempts") or 0)
    off_track = float(meta.get("off_track_attempts", 0) or 0)
    return {
        "demo/discarded_attempts": float(meta["discarded_attempts"]),
        "demo/off_track_rate": off_track / attempts if attempts else float("nan"),
    }


def pedal_alternations(movements: np.ndarray, names: tuple[str, ...]) -> int:
    """How often the driver switches between accelerator and brake (coasting in between ignored)."""
    if "accel" not in names or "brake" not in names:
        return 0
    accel = movements[:, names.index("accel")] > 0
    brake = movements[:, names.index("brake")] > 0
    phase = np.where(brake, -1, np.where(accel, 1, 0))
    phase = phase[phase != 0]
    return int(np.count_nonzero(np.diff(phase)))


def demo_statistics(
    primitives: Primitives, demo: DemoSet | None = None, *, eps_duration_ms: float = 1500.0
) -> DemoStatistics:
    """Statistics of a segmented demonstration (lap times need the tick logs of ``demo``)."""
    from macrolab.generation.candidates import generate_candidates

    bounds = primitives.race_bounds()
    per_race = np.diff(bounds).astype(int).tolist()
    alternations = [
        pedal_alternations(primitives.movements[a:b], primitives.movement_names)
        for a, b in zip(bounds[:-1], bounds[1:], strict=True)
    ]
    candidates = generate_candidates(primitives, eps_duration_ms)
    race_of = primitives.race[candidates.start] if len(candidates) else np.zeros(0, np.int32)
    races = np.unique(primitives.race)
    counts = [int(np.count_nonzero(race_of == r)) for r in races]
    lap_times = demo.lap_times_s() if demo is not None else []
    laps = sum(len(r) for r in lap_times)
    durations = primitives.duration_ms
    return DemoStatistics(
        races=len(races),
        laps_completed=laps,
        lap_times_s=lap_times,
        primitives_per_race=per_race,
        median_hold_ms=float(np.median(durations)) if len(durations) else float("nan"),
        hold_quartiles_ms=(
            (float(np.percentile(durations, 25)), float(np.percentile(durations, 75)))
            if len(durations)
            else (float("nan"), float("nan"))
        ),
        pedal_alternations_per_race=alternations,
        alternations_per_lap=float(sum(alternations) / laps) if laps else float("nan"),
        candidates_per_race=counts,
        eps_duration_ms=float(eps_duration_ms),
        attempts={
            k: int(demo.metadata[k])
            for k in ("attempts", "discarded_attempts", "off_track_attempts")
            if k in demo.metadata
        }
        if demo is not None and "discarded_attempts" in demo.metadata
        else None,
    )
