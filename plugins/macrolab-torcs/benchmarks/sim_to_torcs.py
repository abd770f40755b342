"""Sim-to-TORCS: policies trained on the built-in simulator, evaluated greedily on TORCS, and
the same macro sequence driven on both.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/sim_to_torcs.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR is a finished job of the main job on the built-in simulator (``macrolab
hydra.mode=RUN ...``: its ``.hydra/config.yaml``, ``macro_library.json`` and
``training/q_table.npz``). For each it prints:

1. the greedy policy (epsilon 0) on the built-in simulator and on TORCS, closed loop (the
   policy sees TORCS's states): section time, completed, metres driven, decisions;
2. the built-in greedy run's macro sequence replayed open loop on TORCS (the same macros in
   the same order, whatever the state): where the two cars are after 2, 4, 6, ... s of the
   episode (progress and lateral offset), and how each episode ended.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np
from macrolab.execution.training import evaluate, prepare
from omegaconf import OmegaConf


def setup_for(run: Path, simulator: dict[str, Any]) -> Any:
    """The run's training parts on ``simulator``, with the run's learnt Q-table."""
    cfg = OmegaConf.to_container(OmegaConf.load(run / ".hydra" / "config.yaml"), resolve=False)
    setup = prepare(
        simulator=simulator,
        discretiser=cfg["discretiser"],
        reward=cfg["reward"],
        learner=cfg["learner"],
        training={**cfg["training"], "resume": None, "progress": False},
        library=run / "macro_library.json",
        seed=int(cfg["seed"]),
    )
    q = np.load(run / "training" / "q_table.npz")
    setup.learner.q[...] = q[q.files[0]]
    return setup, cfg


def replay(setup: Any, macros: list[int]) -> dict[str, Any]:
    """Drive a fixed macro sequence open loop; returns the per-tick time, progress, lateral."""
    env, packed = setup.env, setup.macros
    _, info = env.reset(seed=0)
    times, progress, lateral = [0.0], [info["progress_m"]], [info["lateral_m"]]
    status = "running"
    for macro in macros:
        for p in range(packed.offsets[macro], packed.offsets[macro + 1]):
            for _ in range(int(packed.ticks[p])):
                _, _, terminated, truncated, info = env.step(packed.movements[p])
                times.append(info["time_s"])
                progress.append(info["progress_m"])
                lateral.append(info["lateral_m"])
                status = info["status"]
                if terminated or truncated:
                    return {"t": times, "p": progress, "l": lateral, "status": status,
                            "section_time_s": info["section_time_s"]}  # fmt: skip
    return {"t": times, "p": progress, "l": lateral, "status": status + " (macros ran out)",
            "section_time_s": info["section_time_s"]}  # fmt: skip


def at(trace: dict[str, Any], t: float) -> tuple[float, float] | None:
    i = int(np.searchsorted(trace["t"], t))
    if i >= len(trace["t"]):
        return None
    return trace["p"][i], trace["l"][i]


def cell(p: tuple[float, float] | None) -> str:
    return "   -   " if p is None else f"{p[0]:6.1f} m {p[1]:+5.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument(
        "--car",
        nargs="*",
        default=[],
        help="built-in car parameters for the open-loop replay, e.g. power_w=269600 mu=2.396 "
        "(fit_car.py's fit)",
    )
    args = parser.parse_args()
    car = {key: float(value) for key, value in (item.split("=", 1) for item in args.car)}
    for run in args.runs:
        cfg_sim = OmegaConf.to_container(OmegaConf.load(run / ".hydra" / "config.yaml"))[
            "simulator"
        ]
        torcs_sim = {
            "name": "torcs",
            "track": cfg_sim["track"],
            "section": cfg_sim.get("section"),
            "start_m": cfg_sim["start_m"],
            "end_m": cfg_sim["end_m"],
        }
        builtin, cfg = setup_for(run, cfg_sim)
        torcs, _ = setup_for(run, torcs_sim)
        episodes = int(cfg["training"]["episodes"])
        try:
            results = {}
            for name, setup in (("built-in", builtin), ("TORCS", torcs)):
                ev = evaluate(setup, episodes)
                results[name] = ev
                time = f"{ev.section_time_s:.3f} s" if ev.completed else "did not finish"
                metres = ev.path.get("progress_m", [math.nan])[-1] if ev.path else math.nan
                print(
                    f"{run.name} [{cfg['macros']['arm']} seed {cfg['seed']}] greedy on {name:8s}: {time}, "
                    f"{ev.decisions} decisions, {metres:.0f} m, off track {ev.off_track}"
                )
            sequence = results["built-in"].macros
            replayed = builtin
            if car:
                replayed, _ = setup_for(run, {**cfg_sim, "car": {**cfg_sim.get("car", {}), **car}})
            a, b = replay(replayed, sequence), replay(torcs, sequence)
            rows = []
            for t in np.arange(2.0, 20.1, 2.0):
                pa, pb = at(a, t), at(b, t)
                if pa is None and pb is None:
                    break
                rows.append(f"  t={t:4.1f} s  built-in {cell(pa)}   TORCS {cell(pb)}")
            fitted = f" (built-in car with {car})" if car else ""
            print(f"  the built-in greedy macro sequence ({len(sequence)} macros) on both{fitted}:")
            print("\n".join(rows))
            for name, trace in (("built-in", a), ("TORCS", b)):
                end = trace["section_time_s"]
                print(
                    f"  {name}: {trace['status']}"
                    + (f" in {end:.3f} s" if end is not None else f" at {trace['p'][-1]:.0f} m")
                )
        finally:
            if car:
                replayed.env.close()
            builtin.env.close()
            torcs.env.close()


if __name__ == "__main__":
    main()
