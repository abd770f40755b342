"""Replay a job's final greedy run from its saved Q-table, decision by decision (docs/tracks.md).

    python tests/tracks/diagnose_greedy_run.py <job folder> [--probe N]

The job folder is one written with ``tracking=none`` (its ``.hydra/config.yaml``,
``macro_library.json`` and ``training/q_table.npz``), for example
``macrolab experiment=tracks hydra.mode=RUN simulator.track=corkscrew macros=human_table1 seed=2
tracking=none hydra.run.dir=/tmp/stall``. Per decision it prints the car's pose, the state's
bins, the chosen macro's Q and visits against the best alternatives; where the run repeats a
decision in the same state without moving (a stall) it prints the whole Q row there. ``--probe N``: from the
stall, every sequence of N macros (then greedy) is run, and how many finish is printed: whether
any macro gets the car out of it (40 macros: N=1 is 40 runs, N=2 1,600).
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from macrolab.execution.setup import Setup, episode_seed, evaluation_rng, make_executor, prepare
from macrolab.experiment.pipeline import checked_settings

#: A decision that starts in the same state less than this far (progress, m) from the one
#: before it is a stall.
STILL_M = 0.1


def load_job(folder: Path) -> tuple[Setup, list[str], list[int]]:
    """The job's setup with its final Q-table, its macro names and its greedy macro sequence."""
    cfg = yaml.safe_load((folder / ".hydra" / "config.yaml").read_text())
    cfg.pop("hydra", None)
    setup = prepare(
        simulator=checked_settings(cfg), discretiser=cfg["discretiser"], reward=cfg["reward"],
        learner=cfg["learner"], training=cfg["training"],
        library=str(folder / "macro_library.json"), seed=int(cfg["seed"]),
    )  # fmt: skip
    table = np.load(folder / "training" / "q_table.npz")
    setup.learner.q[...] = table["q"]
    setup.learner.visits[...] = table["visits"]
    macros = json.loads((folder / "macro_library.json").read_text())["macros"]
    names = [str(m.get("name", f"m{i}")) for i, m in enumerate(macros)]
    final = json.loads((folder / "training" / "evaluation.json").read_text())["final"]
    return setup, names, [int(m) for m in final["macros"]]


def replay(setup: Setup, sequence: list[int]) -> tuple[Any, list[np.ndarray], list[Any]]:
    """Run ``sequence`` then greedy (the final evaluation's seeds): record, observations, decisions."""
    executor = make_executor(setup)
    discretise = executor.discretiser
    observations: list[np.ndarray] = []

    def observed(observation: Any) -> int:
        observations.append(np.asarray(observation, dtype=np.float64))
        return int(discretise(observation))

    executor.discretiser = observed
    episodes = setup.settings.episodes
    rng = evaluation_rng(setup.seed, episodes)
    decisions: list[Any] = []

    def choose(state: int) -> int:
        i = len(decisions)
        return sequence[i] if i < len(sequence) else setup.learner.greedy(state, rng)

    record = executor.run_episode(
        choose, seed=episode_seed(setup.seed, episodes), on_decision=decisions.append
    )
    return record, observations, decisions


def q_and_visits(setup: Setup, state: int) -> tuple[np.ndarray, np.ndarray]:
    """Q(state, .) as the learner reads it, and the visits summed over the tilings' rows."""
    learner = setup.learner
    return learner.values(state), sum(learner.visits[row] for row in learner.rows(state))


def show(setup: Setup, names: list[str], sequence: list[int]) -> int | None:
    """Print the greedy run decision by decision; the index of the first repeated state."""
    record, observations, decisions = replay(setup, sequence)
    features = list(setup.env.unwrapped.feature_names)
    print(f"finished {record.finished}, off track {record.off_track}, return {record.ret:.2f}")
    for i, d in enumerate(decisions):
        pose = dict(zip(features, observations[i], strict=True))
        q, visits = q_and_visits(setup, d.state)
        best = ", ".join(f"{names[m]} {q[m]:.2f} (n={visits[m]})" for m in np.argsort(-q)[:3])
        print(f"{i:2d} at {pose['progress_m']:6.1f} m, lateral {pose['lateral_m']:5.2f} m, "
              f"heading error {pose['heading_error_rad']:5.2f} rad, {pose['speed_mps']:5.1f} m/s: "
              f"{names[d.macro]} Q {q[d.macro]:.2f} (n={visits[d.macro]}); best {best}")  # fmt: skip
        at = features.index("progress_m")
        moved = i and abs(observations[i][at] - observations[i - 1][at]) > STILL_M
        if i and d.state == decisions[i - 1].state and not moved:
            n_tile = getattr(setup.learner, "n_tile_states", d.state + 1)
            print("stall in state", setup.discretiser.describe(d.state % n_tile))
            for m in np.argsort(-q):
                print(f"  {names[m]:7s} Q {q[m]:8.3f}  visits {visits[m]}")
            return i
    return None


def probe(setup: Setup, names: list[str], prefix: list[int], depth: int) -> None:
    """From the stall, every ``depth``-macro sequence then greedy: how many finish."""
    n = len(names)
    results = []
    for forced in itertools.product(range(n), repeat=depth):
        record, _, _ = replay(setup, [*prefix, *forced])
        results.append((record.finished, record.off_track, [names[m] for m in forced]))
    finished = [r for r in results if r[0]]
    print(f"probe depth {depth}: {len(results)} sequences, {len(finished)} finish, "
          f"{sum(r[1] for r in results)} leave the track")  # fmt: skip
    for r in finished[:10]:
        print("  finishes:", r[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--probe", type=int, default=0, help="macros forced from the stall")
    args = parser.parse_args()
    setup, names, sequence = load_job(args.folder)
    stall = show(setup, names, sequence)
    if args.probe and stall is not None:
        probe(setup, names, sequence[: stall - 1], args.probe)


if __name__ == "__main__":
    main()
