"""Plugin benchmarks: what discovery costs, and the example plugin's DTW beside the built-in.

Run: ``python benchmarks/bench_plugins.py`` (about a minute on one core; needs
``pip install -e plugins/macrolab-tslib``). Every figure is measured in this run, and each
ratio is against a baseline measured in the same run:

1. discovery: in fresh interpreters, the time to scan the entry points and import the
   plugins beside the time to import macrolab and every built-in registry; Hydra composing
   ``generate`` with the search-path plugin against the same composition without it
   (interleaved, so machine load hits both alike);
2. ``tslib_dtw`` (dtaidistance, C) against the built-in ``dtw`` (numba): one distance row
   and Maximin K=40 on the bundled example (paper scale, ~2,000 candidates; the selections
   must be identical), and the full N x N matrix for k-medoids on the first 600 candidates.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

import numpy as np

REPEATS = 5


def interleaved_s(first, second, repeats: int) -> tuple[float, float]:
    """Medians of two timed callables run alternately (machine load hits both alike)."""
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(repeats):
        for function, out in ((first, times[0]), (second, times[1])):
            started = time.perf_counter()
            function()
            out.append(time.perf_counter() - started)
    return statistics.median(times[0]), statistics.median(times[1])


PHASES = """
import json, time
started = time.perf_counter()
from macrolab import registry
for kind in registry.KINDS:
    registry._load_builtins(kind)
builtins = time.perf_counter() - started
started = time.perf_counter()
registry.load_plugins()  # the entry-point scan and the plugins' own imports
plugins = time.perf_counter() - started
print(json.dumps([builtins, plugins, sum(c.provider != "macrolab" for c in registry.all_components())]))
"""


def discovery() -> None:
    import json

    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", PHASES], check=True, capture_output=True, text=True
            ).stdout
        )
        for _ in range(REPEATS)
    ]
    builtins_s = statistics.median(run[0] for run in runs)
    plugins_s = statistics.median(run[1] for run in runs)
    print(f"discovery, in a fresh interpreter (median of {REPEATS})")
    print(f"  import macrolab + every built-in registry  {builtins_s * 1000:7.1f} ms")
    print(
        f"  entry points + {runs[0][2]} plugin components        {plugins_s * 1000:7.1f} ms   "
        f"({plugins_s / builtins_s:.0%} of the built-ins' load)"
    )

    from hydra import compose, initialize_config_module

    from hydra_plugins.macrolab_searchpath import MacrolabSearchPathPlugin

    original = MacrolabSearchPathPlugin.manipulate_search_path

    def compose_generate(active: bool):
        def run() -> None:
            MacrolabSearchPathPlugin.manipulate_search_path = (
                original if active else lambda self, search_path: None
            )
            with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
                compose("generate", overrides=["distance=dtw"])

        return run

    compose_generate(True)()  # Hydra's one-off plugin scan, outside the timing
    without, with_ours = interleaved_s(compose_generate(False), compose_generate(True), 20)
    MacrolabSearchPathPlugin.manipulate_search_path = original
    print("Hydra initialise + compose generate (median of 20, interleaved)")
    print(f"  search-path plugin disabled    {without * 1000:7.1f} ms")
    print(
        f"  enabled (plugin configs added) {with_ours * 1000:7.1f} ms   "
        f"(+{(with_ours - without) * 1000:.1f} ms, x{with_ours / without:.2f})"
    )


def best_of(function, repeats: int = 3) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - started)
    return best, result


def distances() -> None:
    from macrolab import registry
    from macrolab.apps.generate import example_csv
    from macrolab.generation.candidates import generate_candidates
    from macrolab.generation.distances import Spans
    from macrolab.generation.primitive_csv import read_primitive_csv
    from macrolab.generation.selectors import maximin_select

    primitives = read_primitive_csv(example_csv())
    candidates = generate_candidates(primitives, 1500)
    spans = Spans.from_candidates(primitives, candidates)
    builtin = registry.build("distance", {"name": "dtw"})
    plugin = registry.build("distance", {"name": "tslib_dtw"})
    builtin.one_to_all(spans, 0)  # compile (or load the numba cache) outside the timing
    print(f"distance rows, bundled example: {len(candidates):,} candidates (best of 3)")
    row_b, _ = best_of(lambda: builtin.one_to_all(spans, 100))
    row_p, _ = best_of(lambda: plugin.one_to_all(spans, 100))
    print(f"  one row   dtw (numba)        {row_b * 1000:8.1f} ms")
    print(f"  one row   tslib_dtw (C)      {row_p * 1000:8.1f} ms   (x{row_p / row_b:.2f})")
    max_b, chosen_b = best_of(lambda: maximin_select(spans, builtin, 40), repeats=1)
    max_p, chosen_p = best_of(lambda: maximin_select(spans, plugin, 40), repeats=1)
    same = np.array_equal(chosen_b, chosen_p)
    print(f"  maximin K=40  dtw            {max_b:8.2f} s")
    print(
        f"  maximin K=40  tslib_dtw      {max_p:8.2f} s    (x{max_p / max_b:.2f}); "
        f"identical selection: {same}"
    )
    small = Spans.from_candidates(primitives, candidates.subset(np.arange(600)))
    mat_b, full_b = best_of(lambda: builtin.matrix(small, dtype=np.float64), repeats=1)
    mat_p, full_p = best_of(lambda: plugin.matrix(small, dtype=np.float64), repeats=1)
    error = float(np.abs(np.asarray(full_b) - np.asarray(full_p)).max())
    print("  matrix 600 x 600 (k-medoids)")
    print(f"    dtw (numba)                {mat_b:8.2f} s")
    print(
        f"    tslib_dtw (C, 1 thread)    {mat_p:8.2f} s    (x{mat_p / mat_b:.2f}); max |diff| {error:.1e}"
    )


if __name__ == "__main__":
    discovery()
    distances()
