"""Sim-to-TORCS: policies trained on the built-in simulator, evaluated greedily on TORCS, and
the same macro sequence driven on both.

    .venv/bin/python plugins/macrolab-torcs/benchmarks/sim_to_torcs.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR is a finished job of the main job on the built-in simulator: its run folder
(``.hydra/config.yaml``, ``macro_library.json``, ``training/q_table.npz``) or, as jobs now keep
them, its MLflow artifact folder (``outputs/mlartifacts/<run id>/artifacts``: ``config.yaml``,
``macros/macro_library.json``, ``training/q_table.npz``). For each it prints:

1. the greedy policy (epsilon 0) on the built-in simulator and on TORCS, closed loop (the
   policy sees TORCS's states): section time, completed, metres driven, decisions;
2. the built-in greedy run's macro sequence replayed open loop on TORCS (the same macros in
   the same order, whatever the state): where the two cars are after 2, 4, 6, ... s of the
   episode (progress and lateral offset), and how each episode ended; with ``--fit JSON``
   (fit_cornering.py's ``--out``) or ``--car`` also on the built-in car with those parameters.

``--out JSON`` writes it all: both simulators' greedy evaluations (section time, completed,
decisions, metres, the macro sequence and the per-tick path) and the open-loop replays.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from macrolab.execution.training import evaluate, prepare
from omegaconf import OmegaConf


def run_files(run: Path) -> tuple[Path, Path, Path]:
    """(config, macro library, Q-table) of a run folder or of its MLflow artifact folder."""
    for config, library in (
        (run / ".hydra" / "config.yaml", run / "macro_library.json"),
        (run / "config.yaml", run / "macros" / "macro_library.json"),
    ):
        if config.is_file() and library.is_file() and (run / "training" / "q_table.npz").is_file():
            return config, library, run / "training" / "q_table.npz"
    raise SystemExit(
        f"error: {run}: expected a finished run (.hydra/config.yaml, macro_library.json and "
        "training/q_table.npz) or its MLflow artifacts (config.yaml, macros/, training/)"
    )


def setup_for(run: Path, simulator: dict[str, Any]) -> Any:
    """The run's training parts on ``simulator``, with the run's learnt Q-table."""
    config, library, q_table = run_files(run)
    cfg = OmegaConf.to_container(OmegaConf.load(config), resolve=False)
    setup = prepare(
        simulator=simulator,
        discretiser=cfg["discretiser"],
        reward=cfg["reward"],
        learner=cfg["learner"],
        training={**cfg["training"], "resume": None, "progress": False},
        library=library,
        seed=int(cfg["seed"]),
    )
    q = np.load(q_table)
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


def rounded(values: Any) -> list[float]:
    """A per-tick column for the JSON, to 4 decimals (0.1 mm, 0.1 ms)."""
    return np.round(np.asarray(values, dtype=float), 4).tolist()


def summary(ev: Any) -> dict[str, Any]:
    """A greedy evaluation as JSON: section time, completed, decisions, metres, path."""
    path = {key: rounded(value) for key, value in (ev.path or {}).items()}
    return {
        **ev.summary(),
        "metres": path.get("progress_m", [math.nan])[-1] if path else math.nan,
        "macros": list(map(int, ev.macros)),
        "path": path,
    }


def trace_json(trace: dict[str, Any]) -> dict[str, Any]:
    return {
        "status": trace["status"],
        "section_time_s": trace["section_time_s"],
        "end_m": float(trace["p"][-1]),
        "t": rounded(trace["t"]),
        "progress_m": rounded(trace["p"]),
        "lateral_m": rounded(trace["l"]),
    }


def compare(run: Path, car: dict[str, float]) -> dict[str, Any]:
    """Greedy on both simulators, then the built-in greedy macro sequence on each car."""
    config, _, _ = run_files(run)
    cfg_sim = OmegaConf.to_container(OmegaConf.load(config))["simulator"]
    torcs_sim = {
        "name": "torcs",
        "track": cfg_sim["track"],
        "section": cfg_sim.get("section"),
        "start_m": cfg_sim["start_m"],
        "end_m": cfg_sim["end_m"],
    }
    builtin, cfg = setup_for(run, cfg_sim)
    torcs, _ = setup_for(run, torcs_sim)
    setups = {"built-in": builtin, "TORCS": torcs}
    if car:
        fitted_sim = {**cfg_sim, "car": {**(cfg_sim.get("car") or {}), **car}}
        setups["built-in fitted"] = setup_for(run, fitted_sim)[0]
    label = f"{run.name} [{cfg['macros']['arm']} seed {cfg['seed']}]"
    out: dict[str, Any] = {"run": str(run), "arm": cfg["macros"]["arm"], "seed": cfg["seed"]}
    try:
        evaluations = {}
        for name, setup in setups.items():
            ev = evaluate(setup, int(cfg["training"]["episodes"]))
            evaluations[name] = summary(ev)
            time = f"{ev.section_time_s:.3f} s" if ev.completed else "did not finish"
            print(
                f"{label} greedy on {name:15s}: {time}, {ev.decisions} decisions, "
                f"{evaluations[name]['metres']:.0f} m, off track {ev.off_track}"
            )
        out["greedy"] = evaluations
        sequence = evaluations["built-in"]["macros"]
        traces = {name: replay(setup, sequence) for name, setup in setups.items()}
        out["same_sequence"] = {name: trace_json(trace) for name, trace in traces.items()}
        print(f"  the built-in greedy macro sequence ({len(sequence)} macros) on each car:")
        for t in np.arange(2.0, 20.1, 2.0):
            cells = {name: at(trace, t) for name, trace in traces.items()}
            if all(c is None for c in cells.values()):
                break
            print(f"  t={t:4.1f} s  " + "   ".join(f"{n} {cell(c)}" for n, c in cells.items()))
        for name, trace in traces.items():
            end = trace["section_time_s"]
            print(
                f"  {name}: {trace['status']}"
                + (f" in {end:.3f} s" if end is not None else f" at {trace['p'][-1]:.0f} m")
            )
    finally:
        for setup in setups.values():
            setup.env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument(
        "--car",
        nargs="*",
        default=[],
        help="built-in car parameters for a third car, e.g. power_w=269600 mu=2.396",
    )
    parser.add_argument("--fit", type=Path, help="fit_cornering.py --out JSON: its fitted car")
    parser.add_argument("--out", type=Path, help="write the evaluations and replays (JSON)")
    args = parser.parse_args()
    car = json.loads(args.fit.read_text())["fitted"] if args.fit else {}
    car.update({key: float(value) for key, value in (item.split("=", 1) for item in args.car)})
    results = [compare(run, car) for run in args.runs]
    if args.out:
        payload = {"fitted_car": car, "runs": results}
        args.out.write_text(json.dumps(payload, default=lambda v: None if v != v else v))
        print(f"written: {args.out}")


if __name__ == "__main__":
    main()
