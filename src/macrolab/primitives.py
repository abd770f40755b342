"""Primitive actions (the paper's Eq. 1) as a struct of arrays.

A primitive action is M movements held for a duration: ``a_n = [m_n^1 .. m_n^M, d_n]``.
A demonstration becomes thousands of them and the generator spans millions of candidates over
them, so they are stored column-wise, never as one object each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from macrolab.units import DRIVING_MOVEMENTS


@dataclass(frozen=True)
class Primitives:
    """Primitive actions of one or more races, in recorded order.

    Attributes:
        movement_names: the M movement names, e.g. ``("steer", "accel", "brake")``.
        movements: float32[n, M], normalised units (0 = no input).
        duration_ms: int32[n], each > 0.
        race: int32[n], the race (demonstration run) each primitive belongs to; rows of one race
            are contiguous and races appear in increasing order.
    """

    movement_names: tuple[str, ...]
    movements: np.ndarray
    duration_ms: np.ndarray
    race: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.duration_ms)
        if self.movements.shape != (n, len(self.movement_names)):
            raise ValueError(
                f"movements has shape {self.movements.shape}, expected ({n}, {len(self.movement_names)})"
            )
        if self.race.shape != (n,):
            raise ValueError(f"race has shape {self.race.shape}, expected ({n},)")

    @classmethod
    def from_arrays(
        cls,
        movements: np.ndarray,
        duration_ms: np.ndarray,
        race: np.ndarray | None = None,
        movement_names: tuple[str, ...] = DRIVING_MOVEMENTS,
    ) -> Primitives:
        """Build with the canonical dtypes (race 0 throughout when ``race`` is None)."""
        duration = np.ascontiguousarray(duration_ms, dtype=np.int32)
        races = np.zeros(len(duration), np.int32) if race is None else race
        return cls(
            tuple(movement_names),
            np.ascontiguousarray(movements, dtype=np.float32).reshape(len(duration), -1),
            duration,
            np.ascontiguousarray(races, dtype=np.int32),
        )

    def __len__(self) -> int:
        return len(self.duration_ms)

    @property
    def n_races(self) -> int:
        """How many distinct races."""
        return int(len(np.unique(self.race)))

    def race_bounds(self) -> np.ndarray:
        """int64[n_races + 1]: row offsets where each race starts, plus the end."""
        if len(self) == 0:
            return np.zeros(1, np.int64)
        change = np.flatnonzero(np.diff(self.race)) + 1
        return np.concatenate(([0], change, [len(self)])).astype(np.int64)
