"""Benchmarks of the Macro-Action Generation Stage, with baselines measured in the same run.

    .venv/bin/python benchmarks/bench_generation.py                 # default run, ~1-2 minutes
    .venv/bin/python benchmarks/bench_generation.py --kmedoids-sweep  # largest N in 60 s (long)
    .venv/bin/python benchmarks/bench_generation.py --dtw-large       # + maximin/dtw at 200k
    .venv/bin/python benchmarks/bench_generation.py --kmedoids-scale  # CLARA at 200k vs FasterPAM
    .venv/bin/python benchmarks/bench_generation.py --command         # macrolab-generate at 200k

1. Paper scale: one race (~600 primitives, ~2,000 candidates), K = 40, maximin + diff.
2. 200,000 candidates (~100 races), K = 40, maximin + diff, against the obvious vectorised
   NumPy approach (every candidate expanded to ticks and zero-padded into one matrix, one
   broadcast per selection step); the two selections are asserted identical.
3. k-medoids: our compiled float32 distance matrix beside the kmedoids package's FasterPAM on
   it, for growing N; with --kmedoids-sweep, N grows until matrix + FasterPAM exceed 60 s.
5. With --command: ``macrolab-generate`` as a user runs it (a process: start-up, reading the
   CSV, checks, selection, the library file and the Fig. 4 figure) on the 100 synthetic races
   (about 210,000 candidates), cold (an empty numba cache) and warm, against the vectorised
   NumPy baseline in the same run twice over: as a command (``naive_generate.py``: the same
   reader, library file and figure, the naive selection; no Hydra, no numba) and in process
   (tick matrix + selection only), ``--repeats`` pairs of a warm command and the baseline
   command back to back, each with its load. Then what a process pays before its work: the
   interpreter, numpy, numba's import and first cached kernel, ``--help`` (imports + one
   composition) and a refused run (``k=0``: the schemas, one composition and the checks).
4. With --kmedoids-scale: selector=kmedoids at 200,000 candidates (CLARA, the default above
   25,000), its time and peak memory in a process of its own (target 60 s, 2 GB), and at
   20,000 its loss beside FasterPAM's on the full matrix (both losses summed over all 20,000).

Numba compilation is excluded (everything is warmed up first). Single thread throughout.
Times are the best of several runs where a run is short (paper scale: 20; 200k: 3).
Data: synthetic human-like driving (macrolab.generation.synthetic), deterministic seeds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import kmedoids  # noqa: E402
import numpy as np  # noqa: E402
from naive_generate import naive_maximin, naive_tick_matrix  # noqa: E402 - benchmarks/

from macrolab.generation.candidates import generate_candidates  # noqa: E402
from macrolab.generation.distances import DTW, Diff, Spans  # noqa: E402
from macrolab.generation.selectors import maximin_select  # noqa: E402
from macrolab.generation.synthetic import synthetic_driving_primitives  # noqa: E402

K = 40
EPS_MS = 1500


def timed(func, repeats: int = 1) -> tuple[float, object]:
    """Best wall time of ``repeats`` calls (s), and the last result.

    The minimum, as ``timeit`` advises: on a shared machine the other runs measure the load.
    """
    times = []
    result = None
    for _ in range(repeats):
        started = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - started)
    return min(times), result


def paper_scale() -> None:
    primitives = synthetic_driving_primitives(n_races=1, seed=2)
    candidates = generate_candidates(primitives, EPS_MS)
    spans = Spans.from_candidates(primitives, candidates)
    diff, dtw = Diff(), DTW()
    maximin_select(spans, diff, K)  # warm-up (compile or load the numba cache)
    maximin_select(spans, dtw, 3)
    gen_s, _ = timed(lambda: generate_candidates(primitives, EPS_MS), 20)
    ours_s, chosen = timed(lambda: maximin_select(spans, diff, K), 20)
    dtw_s, _ = timed(lambda: maximin_select(spans, dtw, K), 1)
    matrix = naive_tick_matrix(primitives, candidates)
    naive_s, naive = timed(lambda: naive_maximin(matrix, K), 3)
    assert np.array_equal(chosen, naive), "naive and run-length maximin disagree"
    print("1. paper scale: one race")
    print(f"   primitives {len(primitives):,}, candidates {len(candidates):,}, K={K}")
    print(f"   candidates (Eq. 2)             {gen_s * 1e3:8.2f} ms")
    print(f"   maximin + diff (run-length)    {ours_s * 1e3:8.2f} ms   (target < 20 ms)")
    print(
        f"   maximin + diff, naive NumPy    {naive_s * 1e3:8.2f} ms   "
        f"ratio {naive_s / ours_s:5.1f}x  (identical selection)"
    )
    print(f"   maximin + dtw                  {dtw_s * 1e3:8.2f} ms")


def large_scale(n_candidates: int, with_dtw: bool = False) -> None:
    n_races = 100
    primitives = synthetic_driving_primitives(n_races=n_races, seed=0)
    candidates = generate_candidates(primitives, EPS_MS)
    candidates = candidates.subset(np.arange(min(n_candidates, len(candidates))))
    spans = Spans.from_candidates(primitives, candidates)
    diff = Diff()
    maximin_select(spans, diff, 2)  # warm-up
    ours_s, chosen = timed(lambda: maximin_select(spans, diff, K), 3)
    build_s, matrix = timed(lambda: naive_tick_matrix(primitives, candidates), 1)
    naive_s, naive = timed(lambda: naive_maximin(matrix, K), 1)
    identical = np.array_equal(chosen, naive)
    dtw_line = None
    if with_dtw:
        dtw = DTW()
        maximin_select(spans, dtw, 2)
        dtw_s, _ = timed(lambda: maximin_select(spans, dtw, K), 1)
        dtw_line = f"   maximin + dtw (early abandoning) {dtw_s:6.2f} s"
    print(f"2. {len(candidates):,} candidates from {n_races} races, K={K}, one core")
    print(f"   maximin + diff (run-length)    {ours_s:8.3f} s    (target < 1.5 s)")
    print(
        f"   naive NumPy: tick matrix {matrix.shape[0]:,} x {matrix.shape[1]} "
        f"({matrix.nbytes / 2**20:,.0f} MiB) built in {build_s:.2f} s, selection {naive_s:.2f} s"
    )
    print(
        f"   ratio: {naive_s / ours_s:5.1f}x on selection alone, "
        f"{(naive_s + build_s) / ours_s:5.1f}x with the matrix build  (target >= 10x)"
    )
    print(f"   identical selection: {identical}")
    if dtw_line:
        print(dtw_line)
    if not identical:
        raise SystemExit("selections differ")


def kmedoids_scale(sizes: list[int], budget_s: float | None) -> None:
    primitives = synthetic_driving_primitives(n_races=100, seed=0)
    all_candidates = generate_candidates(primitives, EPS_MS)
    diff = Diff()
    warm = Spans.from_candidates(primitives, all_candidates.subset(np.arange(50)))
    diff.matrix(warm)
    print("3. k-medoids (FasterPAM, kmedoids package, n_cpu=1), K=40, diff, float32 matrix")
    print("        N   matrix (ours)   FasterPAM   total    matrix MiB")
    largest = None
    for n in sizes:
        spans = Spans.from_candidates(primitives, all_candidates.subset(np.arange(n)))
        matrix_s, matrix = timed(lambda spans=spans: diff.matrix(spans, dtype=np.float32), 1)
        pam_s, _ = timed(
            lambda matrix=matrix: kmedoids.fasterpam(
                matrix, K, max_iter=100, init="random", random_state=0, n_cpu=1
            ),
            1,
        )
        total = matrix_s + pam_s
        print(
            f"   {n:6,}   {matrix_s:10.2f} s   {pam_s:8.2f} s  {total:6.1f} s"
            f"   {matrix.nbytes / 2**20:10,.0f}"
        )
        del matrix
        if budget_s is not None:
            if total > budget_s:
                break
            largest = n
    if budget_s is not None:
        print(f"   largest N finishing in {budget_s:g} s: {largest:,}" if largest else "   none")


def clara_child(n: int) -> None:
    """Section 4's measured process: selector=kmedoids (method auto: CLARA) at N candidates."""
    import resource

    from macrolab.generation.selectors import KMedoids

    primitives = synthetic_driving_primitives(n_races=100, seed=0)
    candidates = generate_candidates(primitives, EPS_MS)
    candidates = candidates.subset(np.arange(min(n, len(candidates))))
    selector = KMedoids(progress=False)
    started = time.perf_counter()
    selector.select(primitives, candidates, Diff(), K, np.random.default_rng(0))
    took = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    info = selector.last_info
    print(
        f"   N={len(candidates):,}: {info['method']} ({info.get('draws', 1)} samples of "
        f"{info.get('sample', len(candidates)):,}) {took:6.2f} s, peak memory of the process "
        f"{peak:,.0f} MiB  (target 60 s, 2 GB; matrix {info['matrix_s']:.1f} s, FasterPAM "
        f"{info['fasterpam_s']:.1f} s, loss {info.get('loss_s', 0.0):.1f} s)"
    )


def kmedoids_at_scale(n_large: int, n_compare: int) -> None:
    import subprocess

    from macrolab.generation.selectors import KMedoids, medoid_loss

    print(f"4. selector=kmedoids at scale, K={K}, diff (load {os.getloadavg()[0]:.1f})")
    subprocess.run([sys.executable, __file__, "--clara-child", str(n_large)], check=True)
    primitives = synthetic_driving_primitives(n_races=100, seed=0)
    candidates = generate_candidates(primitives, EPS_MS).subset(np.arange(n_compare))
    spans = Spans.from_candidates(primitives, candidates)
    diff = Diff()
    rows = []
    for method in ("exact", "clara"):
        selector = KMedoids(method=method, progress=False)
        took, medoids = timed(
            lambda s=selector: s.select(primitives, candidates, diff, K, np.random.default_rng(0))
        )
        rows.append((method, took, medoid_loss(spans, diff, medoids)))
    (_, exact_s, exact_loss), (_, clara_s, clara_loss) = rows
    print(
        f"   N={n_compare:,}: FasterPAM on the full matrix {exact_s:6.1f} s, loss "
        f"{exact_loss:,.1f}; CLARA {clara_s:6.1f} s, loss {clara_loss:,.1f}: "
        f"{clara_loss / exact_loss:.4f}x FasterPAM's loss, {exact_s / clara_s:.1f}x faster"
    )


def _child_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _process(
    args: list[str], env: dict[str, str] | None = None, expect: int = 0
) -> tuple[float, float, str]:
    """One child process: (wall s, CPU s, its stdout); another exit code than ``expect`` stops
    the benchmark."""
    import subprocess

    began, began_cpu = time.perf_counter(), _child_cpu()
    done = subprocess.run(args, capture_output=True, text=True, env=env)
    if done.returncode != expect:
        raise SystemExit(f"{' '.join(args)}: exit {done.returncode}\n{done.stderr}")
    return time.perf_counter() - began, _child_cpu() - began_cpu, done.stdout


def _same_macros(a_path, b_path) -> bool:
    """Two library files hold the same macros in the same order (metadata aside)."""
    from macrolab.generation.library import MacroLibrary

    a, b = MacroLibrary.load(a_path), MacroLibrary.load(b_path)
    return len(a) == len(b) and all(
        np.array_equal(x.movements, y.movements) and np.array_equal(x.duration_ms, y.duration_ms)
        for x, y in zip(a.macros, b.macros, strict=True)
    )


TINY_KERNEL = """
import numba
@numba.njit(cache=True)
def tiny(x):
    return x + 1
"""


def _floor(scratch, env: dict[str, str]) -> list[tuple[str, float, float]]:
    """What every run of the command pays before its own work, each as its own process."""
    from pathlib import Path

    python = sys.executable
    app = str(Path(python).parent / "macrolab-generate")
    (Path(scratch) / "tiny_kernel.py").write_text(TINY_KERNEL)
    kernel = [python, "-c", "import tiny_kernel; tiny_kernel.tiny(1)"]
    kernel_env = {**env, "PYTHONPATH": str(scratch)}
    _process(kernel, kernel_env)  # compile it once: the rows are warm
    _process([app, "--help"], env)  # the schema cache --help reads
    rows = []
    for label, args, child_env, expect in (
        ("python -c pass", [python, "-c", "pass"], env, 0),
        ("python -c 'import numpy'", [python, "-c", "import numpy"], env, 0),
        ("python -c 'import numba'", [python, "-c", "import numba"], env, 0),
        ("numba: import + first cached kernel", kernel, kernel_env, 0),
        ("macrolab-generate --help (Hydra: one composition)", [app, "--help"], env, 0),
        # start-up, the distance and selector schemas, one composition, the checks; no kernel
        ("macrolab-generate k=0 (refused after its checks)", [app, "k=0"], env, 2),
    ):
        runs = [_process(args, child_env, expect)[:2] for _ in range(3)]
        rows.append((label, *min(runs, key=lambda r: r[1])))
    return rows


def whole_command(repeats: int = 3) -> None:
    import tempfile
    from pathlib import Path

    from macrolab.generation.primitive_csv import write_primitive_csv

    primitives = synthetic_driving_primitives(n_races=100, seed=0)
    candidates = generate_candidates(primitives, EPS_MS)
    app = Path(sys.executable).parent / "macrolab-generate"
    naive_app = Path(__file__).with_name("naive_generate.py")
    print(
        f"5. macrolab-generate as a command, {len(candidates):,} candidates, K={K}, "
        f"maximin + diff, figure included (load {os.getloadavg()[0]:.1f})"
    )
    with tempfile.TemporaryDirectory() as scratch:
        csv = Path(scratch) / "races.csv"
        write_primitive_csv(csv, primitives)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(scratch) / "numba")}
        out = Path(scratch) / "out"
        args = [str(app), f"input={csv}", f"output={out}", f"k={K}", "selector.progress=false"]
        cold_wall, cold_cpu, _ = _process(args, env)  # an empty numba cache, filled here
        pairs = []  # (warm command, baseline command) back to back, each pair at its own load
        for _ in range(repeats):
            command = _process(args, env)
            naive_out = Path(scratch) / "naive"
            naive = _process(
                [sys.executable, str(naive_app), str(csv), str(naive_out), str(K)], env
            )
            pairs.append((command, naive[:2], os.getloadavg()[0]))
        assert (out / "macros.png").is_file() and (out / "macro_library.json").is_file()
        same = _same_macros(naive_out / "macro_library.json", out / "macro_library.json")
        floor = _floor(scratch, env)
    began_cpu = time.process_time()
    build_s, matrix = timed(lambda: naive_tick_matrix(primitives, candidates), 1)
    naive_s, naive_chosen = timed(lambda matrix=matrix: naive_maximin(matrix, K), 1)
    baseline_cpu = time.process_time() - began_cpu
    del matrix
    spans = Spans.from_candidates(primitives, candidates)
    diff = Diff()
    maximin_select(spans, diff, 2)
    select_s, chosen = timed(lambda: maximin_select(spans, diff, K), 3)
    baseline = build_s + naive_s
    print(f"   command, cold numba cache: {cold_wall:6.2f} s wall, {cold_cpu:5.2f} s CPU")
    print("   warm command and the baseline as a command (benchmarks/naive_generate.py: read, "
          "tick matrix, selection, library, figure), back to back:")  # fmt: skip
    for (wall, cpu, _), (naive_wall, naive_cpu), load in pairs:
        print(f"     command {wall:6.2f} s wall {cpu:5.2f} s CPU; baseline {naive_wall:6.2f} s "
              f"wall {naive_cpu:5.2f} s CPU: {naive_wall / wall:5.1f}x wall, "
              f"{naive_cpu / cpu:5.1f}x CPU (target >= 10x)  (load {load:.1f})")  # fmt: skip
    best = min(cpu for (_, cpu, _), _, _ in pairs)
    best_naive = min(naive_cpu for _, (_, naive_cpu), _ in pairs)
    print(f"   best of {repeats}: command {best:.2f} s CPU, baseline {best_naive:.2f} s CPU: "
          f"{best_naive / best:.1f}x; same macros: {same}")  # fmt: skip
    print(
        f"   baseline in process: tick matrix {build_s:.2f} s + selection {naive_s:.2f} s = "
        f"{baseline:.2f} s wall, {baseline_cpu:.2f} s CPU ({baseline_cpu / best:.1f}x the best "
        f"command CPU); identical selection: {np.array_equal(chosen, naive_chosen)}"
    )
    phases = next(line for line in pairs[-1][0][2].splitlines() if "seconds" in line)
    print(f"   the warm command's own phases (wall, from its summary): {phases.split(None, 1)[1]}")
    print("   what a process pays before that work (best of 3, warm caches):")
    for label, wall, cpu in floor:
        print(f"     {label:<52s} {wall:6.2f} s wall {cpu:6.2f} s CPU")
    print(
        f"   in-process selection {select_s:.3f} s  ratio {baseline / select_s:5.1f}x  (target >= 30x)"
        f"  (load {os.getloadavg()[0]:.1f})"
    )
    if not (same and np.array_equal(chosen, naive_chosen)):
        raise SystemExit("the command and the baseline chose different macros")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=200_000, help="large-scale N")
    parser.add_argument(
        "--kmedoids-sizes", type=int, nargs="+", default=[2_000, 5_000, 10_000], help="N values"
    )
    parser.add_argument(
        "--kmedoids-sweep",
        action="store_true",
        help="grow N (10k steps from 10k) until matrix + FasterPAM exceed 60 s",
    )
    parser.add_argument(
        "--dtw-large", action="store_true", help="also time maximin + dtw at the large scale"
    )
    parser.add_argument(
        "--kmedoids-scale",
        action="store_true",
        help="selector=kmedoids at 200,000 candidates, and its loss against FasterPAM at 20,000",
    )
    parser.add_argument("--clara-child", type=int, help=argparse.SUPPRESS)
    parser.add_argument(
        "--command", action="store_true", help="macrolab-generate at 200k, cold and warm"
    )
    parser.add_argument(
        "--repeats", type=int, default=3, help="--command: warm command + baseline pairs"
    )
    args = parser.parse_args(argv)
    if args.clara_child:
        clara_child(args.clara_child)
        return 0
    if args.kmedoids_scale:
        kmedoids_at_scale(args.candidates, 20_000)
        return 0
    if args.command:
        whole_command(args.repeats)
        return 0
    paper_scale()
    large_scale(args.candidates, args.dtw_large)
    if args.kmedoids_sweep:
        kmedoids_scale(list(range(10_000, 80_001, 5_000)), 60.0)
    else:
        kmedoids_scale(args.kmedoids_sizes, None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
