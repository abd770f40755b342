"""Benchmark: a job's 17 greedy evaluations (every 500 episodes and the final), generic vs compiled.

    .venv/bin/python benchmarks/bench_evaluation.py

On the learnt Q-table of an 8,000-episode compiled training run (``macrolab-train``'s config,
the human_table1 library, E-Track 5 0..390 m): the same evaluations through ``env.step()`` and
in numba (issue 21), their ratio in the same run, whether they agree to the bit, and the load.
Each path's time is the best of ``ROUNDS`` rounds in CPU seconds (on a shared machine the wall
clock measures the load).
"""

import os
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

import macrolab
from macrolab.execution.evaluation import evaluate
from macrolab.execution.setup import prepare
from macrolab.execution.training import train

lib = str(Path(macrolab.__file__).parent / "conf/macro_libraries/human_table1.yaml")
with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
    cfg = OmegaConf.to_container(
        compose("train", overrides=[f"library={lib}", "simulator.end_m=390"]), resolve=True
    )
parts = dict(
    simulator=cfg["simulator"],
    discretiser=cfg["discretiser"],
    reward=cfg["reward"],
    learner=cfg["learner"],
    training={**cfg["training"], "progress": False},
    library=lib,
    seed=0,
)
result = train(**parts)
setup = prepare(**parts)
setup.learner.q[...] = result.q
episodes = list(range(500, 8001, 500)) + [8000]
evaluate(setup, 0, path="compiled")  # numba load
ROUNDS = 5
timings = {}
for path in ("generic", "compiled"):
    best = float("inf")
    for _ in range(ROUNDS):
        began = time.process_time()
        runs = [evaluate(setup, e, path=path) for e in episodes]
        best = min(best, time.process_time() - began)
    timings[path] = (best, runs)
(g, gr), (c, cr) = timings["generic"], timings["compiled"]
same = all(
    a.summary() == b.summary() and all(np.array_equal(a.path[k], b.path[k]) for k in a.path)
    for a, b in zip(gr, cr, strict=True)
)
print(
    f"17 greedy evaluations, best of {ROUNDS} in CPU time: generic {g:.2f} s, "
    f"compiled {c * 1000:.1f} ms ({g / c:,.0f}x), equal: {same}, "
    f"final {cr[-1].section_time_s:.3f} s, load {os.getloadavg()[0]:.2f}"
)
