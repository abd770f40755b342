"""Benchmark of the Macro-Action Execution Stage: compiled vs generic path vs a bare loop.

    .venv/bin/python benchmarks/bench_execution.py                # 8,000 MC episodes, 40 macros
    .venv/bin/python benchmarks/bench_execution.py --episodes 2000 --generic-episodes 50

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

Prints the figures and the ratios (compiled / bare, generic / compiled, 4 tilings / 1).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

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
    sim.reset(state, segments, track_info, course, start[0], start[1], start[2])
    episodes = 0
    for _ in range(n_ticks):
        status = sim.step_tick(state, 0.0, 0.6, 0.0, segments, track_info, car, course)
        if status != sim.RUNNING:
            sim.reset(state, segments, track_info, course, start[0], start[1], start[2])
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
    root = Path(__file__).resolve().parents[1] / "src" / "macrolab" / "conf"
    return OmegaConf.to_container(OmegaConf.load(root / group / f"{option}.yaml"))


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8000)
    parser.add_argument("--generic-episodes", type=int, default=200)
    parser.add_argument("--bare-ticks", type=int, default=5_000_000)
    parser.add_argument("--end-m", type=float, default=390.0, help="section end (start: 0)")
    parser.add_argument("--library", help="a macro library file (default: PbD from demos)")
    args = parser.parse_args()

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


if __name__ == "__main__":
    main()
