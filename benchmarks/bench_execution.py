"""Benchmark of the Macro-Action Execution Stage: compiled vs generic path vs a bare loop.

    .venv/bin/python benchmarks/bench_execution.py                # 8,000 MC episodes, 40 macros
    .venv/bin/python benchmarks/bench_execution.py --episodes 2000 --generic-episodes 50
    .venv/bin/python benchmarks/bench_execution.py --against /tmp/main/src/macrolab/execution/compiled.py

Measures, in one run on the built-in simulator's default E-Track 5 section:

0. the 40 PbD macros: the scripted demonstrator's 10 races x 2 laps, segmented, 40 chosen by
   maximin over diff (the paper's method), or ``--library``;
1. a bare compiled bicycle-model loop: ``step_tick`` with one constant action, reset when the
   episode ends (no executor, no learner, no reward): the baseline;
2. ``train()`` on the compiled path: 8,000 Monte Carlo episodes over the 40 macros on the
   section 0..390 m of E-Track 5 from a standing start (``experiment=paper``'s section: the
   scripted demonstrator drives it in 15.04 s on average, the paper's "15 s section"), the default grid, reward and learner, composed from ``conf/train.yaml`` as ``macrolab-train``
   does; ticks per second of training (numba compilation excluded by a warm-up run);
3. ``train()`` on the generic path (``env.step()`` through gymnasium) on the same task;
4. ``train()`` on the compiled path with 4 tilings (tile coding, the main job's grid).

Prints the figures and the ratios (compiled / bare, generic / compiled, 4 tilings / 1), with
the load average. ``--against FILE`` then times another version of ``execution/compiled.py``
(a checkout of main's, say) against this one, alternating runs of both in this process, with one
grid and with 4 tilings, in ticks per CPU second of the compiled loop: the best of ``--rounds``
each and the median ratio (a change of the compiled loop must not make it slower).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib.util
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
from hydra import compose, initialize_config_module
from numba import njit
from omegaconf import OmegaConf

from macrolab import registry
from macrolab.execution.compiled import simulator_model
from macrolab.execution.training import train
from macrolab.generation.library import MacroLibrary
from macrolab.generation.stage import generate_library
from macrolab.simulators.track_driving import compiled as sim


@njit(cache=True)
def bare_loop(n_ticks, segments, track_info, car, course, start):
    """The baseline: the simulator's compiled step in a loop, one constant action."""
    state = np.zeros(sim.N_STATE)
    sim.reset(state, segments, track_info, course, start[0], start[1], start[2], start[3])
    episodes = 0
    for _ in range(n_ticks):
        status = sim.step_tick(state, 0.0, 0.6, 0.0, segments, track_info, car, course)
        if status != sim.RUNNING:
            sim.reset(state, segments, track_info, course, start[0], start[1], start[2], start[3])
            episodes += 1
    return episodes


def pbd_library(cfg, out: Path, k: int = 40):
    """The paper's pipeline: scripted demonstrations (10 races x 2 laps), maximin over diff."""
    from macrolab.demonstrations.collect import collect_demonstrations

    demonstrator = composed_node("demonstrator", "scripted")
    segmentation = composed_node("segmentation", "default")
    collected = collect_demonstrations(
        cfg["simulator"], demonstrator, segmentation, seed=0, out_dir=out
    )
    primitives = collected.primitives
    result = generate_library(
        primitives,
        k=k,
        eps_duration_ms=1500,
        distance={"name": "diff"},
        selector={"name": "maximin"},
    )
    return result.library


def composed_node(group: str, option: str) -> dict:
    """One config group's node as the main job composes it (its schema's defaults included)."""
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"{group}={option}"])
    return OmegaConf.to_container(cfg[group], resolve=True)


def composed(overrides: list[str]):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="train", overrides=["library=unused", *overrides])
    return OmegaConf.to_container(cfg, resolve=False)


def run_train(cfg, library, episodes, path, out):
    training = {**cfg["training"], "episodes": episodes, "path": path, "progress": False,
                "eval_every": episodes, "checkpoint_every": episodes}  # fmt: skip
    return train(
        simulator=cfg["simulator"],
        discretiser=cfg["discretiser"],
        reward=cfg["reward"],
        learner=cfg["learner"],
        training=training,
        library=library,
        seed=0,
        out_dir=out,
    )


def load_average() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def load_compiled(path: str) -> ModuleType:
    """Another version of ``macrolab/execution/compiled.py``, imported as a module of its own.

    It is imported from a copy in a folder of its own (named by its content), so that its
    numba cache, made under this module name, is never the one its checkout's own runs load."""
    try:
        text = Path(path).read_bytes()
    except OSError as err:
        raise SystemExit(f"error: --against {path}: {err.strerror}") from None
    copy = Path(tempfile.gettempdir(), "macrolab-against", hashlib.sha256(text).hexdigest()[:16])
    copy.mkdir(parents=True, exist_ok=True)
    if not (copy / "compiled.py").exists():  # written once: numba's cache keys on its mtime
        (copy / "compiled.py").write_bytes(text)
    spec = importlib.util.spec_from_file_location(
        "macrolab.execution._compiled_against", copy / "compiled.py"
    )
    if spec is None or spec.loader is None:
        raise SystemExit(f"error: --against {path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    # importable by name, so that numba's cache finds it again on the next run
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@contextlib.contextmanager
def compiled_path(module: ModuleType) -> Iterator[None]:
    """Training's compiled path runs ``module`` (``from macrolab.execution import compiled``)."""
    import macrolab.execution
    import macrolab.execution.compiled as this

    sys.modules["macrolab.execution.compiled"] = macrolab.execution.compiled = module
    try:
        yield
    finally:
        sys.modules["macrolab.execution.compiled"] = macrolab.execution.compiled = this


def cpu_timed(module: ModuleType) -> list[float]:
    """Count the CPU seconds spent in ``module.CompiledRunner.run`` (the compiled loop and its
    block bookkeeping, without setup and evaluation) into the returned one-element list."""
    spent = [0.0]
    run = module.CompiledRunner.run

    def timed_run(self, *args, **kwargs):
        began = time.process_time()
        try:
            return run(self, *args, **kwargs)
        finally:
            spent[0] += time.process_time() - began

    module.CompiledRunner.run = timed_run
    return spent


def compare(cfg, library, against: str, episodes: int, rounds: int, out: Path) -> None:
    """Alternate this compiled path and ``against``'s, ``rounds`` times; print each one's best
    ticks per CPU second of its compiled loop (on a shared machine the wall clock measures the
    load) and the median over rounds of this / against, measured back to back."""
    import macrolab.execution.compiled as this

    versions = {"this": this, "against": load_compiled(against)}
    spent = {name: cpu_timed(module) for name, module in versions.items()}
    for tilings in (1, 4):
        run_cfg = {**cfg, "discretiser": {**cfg["discretiser"], "tilings": tilings}}
        rates: dict[str, list[float]] = {name: [] for name in versions}
        for r in range(rounds):
            order = list(versions.items())
            for name, module in order if r % 2 == 0 else order[::-1]:  # no order bias
                with compiled_path(module):
                    if r == 0:  # numba compile / cache load
                        run_train(run_cfg, library, 4, "compiled", out / f"warm-{name}-{tilings}")
                    spent[name][0] = 0.0
                    result = run_train(
                        run_cfg, library, episodes, "compiled", out / f"{name}-{tilings}-{r}"
                    )
                rates[name].append(int(result.curves.ticks.sum()) / spent[name][0])
        paired = np.median(np.array(rates["this"]) / np.array(rates["against"]))
        print(f"against    {tilings} tiling(s), {rounds} rounds: best this {max(rates['this']):,.0f}, "
              f"against {max(rates['against']):,.0f} ticks per CPU s; median this / against = "
              f"{paired:.1%}; {load_average()}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8000)
    parser.add_argument("--generic-episodes", type=int, default=200)
    parser.add_argument("--bare-ticks", type=int, default=5_000_000)
    parser.add_argument("--end-m", type=float, default=390.0, help="section end (start: 0)")
    parser.add_argument("--library", help="a macro library file (default: PbD from demos)")
    parser.add_argument("--against", help="another execution/compiled.py to time against this")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each with --against")
    args = parser.parse_args()
    print(load_average())

    cfg = composed([f"simulator.end_m={args.end_m}"])
    if args.library:
        library = MacroLibrary.load(args.library)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            library = pbd_library(cfg, Path(tmp))
    env = registry.build("simulator", cfg["simulator"])
    model = simulator_model(env)
    arrays = (model["segments"], model["track_info"], model["car"], model["course"], model["start"])
    section = float(model["course"][sim.C_SECTION_LENGTH])
    print(f"task       E-Track 5 section of {section:.0f} m, {len(library)} macros, "
          f"{cfg['learner']['name']}, grid over {', '.join(cfg['discretiser']['features'])}")  # fmt: skip

    bare_loop(1000, *arrays)
    began = time.perf_counter()
    bare_loop(args.bare_ticks, *arrays)
    bare_s = time.perf_counter() - began
    bare_rate = args.bare_ticks / bare_s
    print(f"bare       {args.bare_ticks:,} ticks in {bare_s:.2f} s: {bare_rate:,.0f} ticks/s")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_train(cfg, library, 4, "compiled", tmp / "warm")  # numba compile / cache load
        compiled = run_train(cfg, library, args.episodes, "compiled", tmp / "compiled")
        generic = run_train(cfg, library, args.generic_episodes, "generic", tmp / "generic")
        tiled_cfg = {**cfg, "discretiser": {**cfg["discretiser"], "tilings": 4}}
        run_train(tiled_cfg, library, 4, "compiled", tmp / "warm-tiled")
        tiled = run_train(tiled_cfg, library, args.episodes, "compiled", tmp / "tiled")

    ticks = int(compiled.curves.ticks.sum())
    finished = compiled.curves.finished
    print(f"compiled   {args.episodes:,} episodes, {ticks:,} ticks in {compiled.wall_s:.2f} s: "
          f"{compiled.ticks_per_s:,.0f} ticks/s")  # fmt: skip
    final = compiled.final
    greedy = f"{final.section_time_s:.3f} s" if final.completed else "did not finish"
    print(f"           finished {finished[-1000:].mean():.0%} of the last 1,000 episodes; "
          f"greedy eval {greedy}")  # fmt: skip
    print(f"generic    {args.generic_episodes:,} episodes, {int(generic.curves.ticks.sum()):,} "
          f"ticks in {generic.wall_s:.2f} s: {generic.ticks_per_s:,.0f} ticks/s")  # fmt: skip
    print(
        f"ratio      compiled / bare loop  = {compiled.ticks_per_s / bare_rate:.1%} (target >= 10%)"
    )
    print(f"ratio      compiled / generic    = {compiled.ticks_per_s / generic.ticks_per_s:,.0f}x")
    print(f"ratio      generic / bare loop   = {generic.ticks_per_s / bare_rate:.2%}")
    print(f"tiled      4 tilings, {args.episodes:,} episodes in {tiled.wall_s:.2f} s: "
          f"{tiled.ticks_per_s:,.0f} ticks/s")  # fmt: skip
    print(f"ratio      4 tilings / 1 grid    = {tiled.ticks_per_s / compiled.ticks_per_s:.1%}")
    print(load_average())
    if args.against:
        with tempfile.TemporaryDirectory() as tmp:
            compare(cfg, library, args.against, args.episodes, args.rounds, Path(tmp))


if __name__ == "__main__":
    main()
