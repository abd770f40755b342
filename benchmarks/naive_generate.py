"""The vectorised NumPy baseline of the generation stage, as a whole command.

    python benchmarks/naive_generate.py races.csv out_dir [k]

What ``macrolab-generate`` does for maximin + diff, done the obvious NumPy way and nothing
else: read the CSV (macrolab's reader), the candidates (Eq. 2), every candidate expanded to
ticks and zero-padded into one float64 matrix, one broadcast per Maximin step (Eq. 5-7), the
library file and the Fig. 4 PNG (macrolab's Pillow figure). No Hydra, no numba, no checks:
``bench_generation.py --command`` times it beside the real command, in the same run.
The two functions are also the in-process baseline of ``bench_generation.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from macrolab.generation.candidates import Candidates, generate_candidates
from macrolab.primitives import Primitives
from macrolab.units import TICK_MS


def naive_tick_matrix(primitives: Primitives, candidates: Candidates) -> np.ndarray:
    """Every candidate expanded to ticks and zero-padded: float64[N, T_max * M]."""
    ticks = primitives.duration_ms.astype(np.int64) // TICK_MS
    cumulative = np.concatenate(([0], np.cumsum(ticks)))
    n_ticks = cumulative[candidates.stop] - cumulative[candidates.start]
    t_max = int(n_ticks.max())
    m = primitives.movements.shape[1]
    series = np.repeat(primitives.movements.astype(np.float64), ticks, axis=0)
    out = np.zeros((len(candidates), t_max, m))
    # position of each tick inside its candidate, laid out candidate by candidate
    rows = np.repeat(np.arange(len(candidates)), n_ticks)
    offsets = np.arange(int(n_ticks.sum())) - np.repeat(np.cumsum(n_ticks) - n_ticks, n_ticks)
    source = np.repeat(cumulative[candidates.start], n_ticks) + offsets
    out[rows, offsets] = series[source]
    return out.reshape(len(candidates), t_max * m)


def naive_maximin(matrix: np.ndarray, k: int) -> np.ndarray:
    """Eq. 5-7 with one broadcast per step over the padded tick matrix."""
    chosen = [0]
    nearest = np.sqrt(((matrix - matrix[0]) ** 2).sum(axis=1))
    taken = np.zeros(len(matrix), bool)
    taken[0] = True
    for _ in range(1, k):
        best = int(np.argmax(np.where(taken, -1.0, nearest)))
        chosen.append(best)
        taken[best] = True
        np.minimum(nearest, np.sqrt(((matrix - matrix[best]) ** 2).sum(axis=1)), out=nearest)
    return np.array(chosen)


def main(argv: list[str]) -> int:
    """Read, select, write the library and the figure; print the chosen indices."""
    from macrolab.generation.figures import plot_macros
    from macrolab.generation.library import MacroLibrary
    from macrolab.primitive_csv import read_primitive_csv

    csv, out = Path(argv[0]), Path(argv[1])
    k = int(argv[2]) if len(argv) > 2 else 40
    primitives = read_primitive_csv(csv)
    candidates = generate_candidates(primitives, 1500)
    chosen = naive_maximin(naive_tick_matrix(primitives, candidates), k)
    library = MacroLibrary.from_candidates(
        primitives, candidates, chosen, selector="maximin", distance="diff", source=str(csv)
    )
    out.mkdir(parents=True, exist_ok=True)
    library.save(out / "macro_library.json")
    plot_macros(library, out / "macros.png")
    print(" ".join(map(str, chosen.tolist())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
