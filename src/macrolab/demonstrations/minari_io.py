"""Demonstrations as a Minari dataset (Farama's offline-RL format), and back.

    python -m macrolab.demonstrations.minari_io export outputs/.../demo.csv.gz datasets/
    python -m macrolab.demonstrations.minari_io import datasets/ macrolab/e_track_5/scripted-v0 back.csv.gz

:func:`to_minari` writes a :class:`~macrolab.demonstrations.demofile.DemoSet` as a Minari
dataset under a root folder, laid out as Minari's own local store
(``<root>/<dataset_id>/data``), so ``MINARI_DATASETS_PATH=<root>`` and
``minari.load_dataset(dataset_id)`` read it, and so do offline-RL libraries that take a
``MinariDataset``. :func:`from_minari` reads it back into a ``DemoSet`` equal to the original.
Neither touches the network (``load_dataset`` is never asked to download).

One race is one episode:

- ``observations`` (T + 1 rows): the demo's state columns (``x``, ``y``, ``progress_m``,
  ``distance_m``, ``lateral_m``, ``speed_mps``, those the demo has), the start state first;
  a demo with movements only has the elapsed time in seconds instead;
- ``actions`` (T rows): the movements held in each tick, normalised units;
- ``rewards``: metres gained along the track in each tick (``distance_m``; 0 without it): the
  shaping term of macrolab's rewards, not the training reward, which a user picks later;
- ``terminations`` on the last tick of a race that finished or left the track,
  ``truncations`` on the last tick of any other;
- ``infos["lap"]``: laps completed (when the demo has them).

The demo's own format (:mod:`~macrolab.demonstrations.demofile`) stays the source of truth for
its metadata (simulator, track, demonstrator, seed, lap times, per-race start): it is carried
whole in the dataset's metadata under ``macrolab``, which is what makes the trip exact.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.demonstrations.demofile import FORMAT, VERSION, DemoSet
from macrolab.demonstrations.recording import STATE_FIELDS, RaceLog
from macrolab.errors import DataFileError, MacrolabError
from macrolab.units import MOVEMENT_RANGES

#: The key of the dataset metadata that holds the demo's own metadata.
METADATA_KEY = "macrolab"
TIME_OBSERVATION = "time_s"


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise MacrolabError('Minari is not installed: pip install -e ".[minari]"') from None
    return minari


def default_dataset_id(demo: DemoSet) -> str:
    """``macrolab/<track>/<demonstrator>-v0``: Minari's ``namespace/env/name-version``."""
    track = str(demo.metadata.get("track") or "track").replace("/", "_")
    demonstrator = demo.metadata.get("demonstrator") or "demo"
    if isinstance(demonstrator, dict):
        demonstrator = demonstrator.get("name", "demo")
    return f"macrolab/{track}/{str(demonstrator).replace('/', '_')}-v0"


def _state_columns(demo: DemoSet) -> list[str]:
    return [
        name for name in STATE_FIELDS if demo.races and all(name in r.states for r in demo.races)
    ]


def to_minari(
    demo: DemoSet,
    root: str | Path,
    dataset_id: str | None = None,
    *,
    data_format: str = "arrow",
) -> Path:
    """Write ``demo`` as Minari dataset ``dataset_id`` under ``root``; returns its ``data``
    folder. Refuses to overwrite an existing dataset (Minari's rule)."""
    from gymnasium import spaces

    minari = _minari()
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    if not demo.races:
        raise MacrolabError("the demonstration has no race to export")
    dataset_id = dataset_id or default_dataset_id(demo)
    data_path = Path(root) / dataset_id / "data"
    if data_path.exists():
        raise DataFileError(data_path, "a Minari dataset is already there (choose another id)")
    columns = _state_columns(demo)
    names = demo.movement_names
    low = np.array([MOVEMENT_RANGES.get(n, (-np.inf, np.inf))[0] for n in names], np.float32)
    high = np.array([MOVEMENT_RANGES.get(n, (-np.inf, np.inf))[1] for n in names], np.float32)
    action_space = spaces.Box(low, high, dtype=np.float32)
    width = len(columns) or 1
    observation_space = spaces.Box(-np.inf, np.inf, (width,), dtype=np.float64)
    has_lap = all(r.lap is not None and len(r.lap) == len(r) for r in demo.races)
    buffers = [
        _episode(i, race, columns, has_lap, EpisodeBuffer) for i, race in enumerate(demo.races)
    ]
    data_path.parent.mkdir(parents=True, exist_ok=True)
    storage = MinariStorage.new(
        data_path,
        observation_space=observation_space,
        action_space=action_space,
        data_format=data_format,
    )
    storage.update_metadata(
        {
            "dataset_id": dataset_id,
            "minari_version": minari.__version__,
            "algorithm_name": f"demonstration ({demo.metadata.get('demonstrator') or 'unknown'})",
            "description": "A macrolab demonstration: one race per episode; observations "
            f"{columns or [TIME_OBSERVATION]}, actions {list(names)} (normalised), rewards = "
            "metres gained along the track per tick.",
            METADATA_KEY: {
                "format": FORMAT,
                "version": VERSION,
                "metadata": json.loads(json.dumps(demo.metadata, default=str)),
                "movement_names": list(names),
                "observation_columns": columns or [TIME_OBSERVATION],
                "dt_ms": demo.dt_ms,
                "races": [
                    {
                        "start": race.start,
                        "lap_times_s": list(race.lap_times_s),
                        "finished": bool(race.finished),
                        "off_track": bool(race.off_track),
                    }
                    for race in demo.races
                ],
            },
        }
    )
    storage.update_episodes(buffers)
    return data_path


def _episode(index: int, race: RaceLog, columns: list[str], has_lap: bool, buffer: Any) -> Any:
    n = len(race)
    if columns:
        start = np.array([race.start.get(c, np.nan) for c in columns], np.float64)
        table = np.column_stack([race.states[c] for c in columns]).astype(np.float64)
        observations = np.vstack((start[None], table))
    else:
        observations = (np.arange(n + 1, dtype=np.float64) * race.dt_ms / 1000.0)[:, None]
    if "distance_m" in race.states:
        distance = np.concatenate(([race.start.get("distance_m", 0.0)], race.states["distance_m"]))
        rewards = np.diff(distance)
    else:
        rewards = np.zeros(n)
    ended = bool(race.finished or race.off_track)
    terminations = np.zeros(n, bool)
    truncations = np.zeros(n, bool)
    if n:
        terminations[-1] = ended
        truncations[-1] = not ended
    # a list, not an array: Minari 0.5.4's arrow storage cannot read back a 1-D array info
    infos = {"lap": [0, *(int(v) for v in race.lap)]} if has_lap and race.lap is not None else {}
    return buffer(
        id=index,
        observations=observations,
        actions=np.asarray(race.movements, np.float32),
        rewards=list(rewards),
        terminations=list(terminations),
        truncations=list(truncations),
        infos=infos,
    )


def from_minari(root: str | Path, dataset_id: str | None = None) -> DemoSet:
    """Read a dataset written by :func:`to_minari` back into a :class:`DemoSet`.

    ``root`` is the datasets root (with ``dataset_id``) or the dataset's ``data`` folder itself.
    """
    _minari()
    from minari import MinariDataset

    path = Path(root) if dataset_id is None else Path(root) / dataset_id / "data"
    if not (path / "metadata.json").is_file():
        raise DataFileError(path, "no Minari dataset here (no metadata.json)")
    dataset = MinariDataset(path)
    meta = dataset.storage.metadata.get(METADATA_KEY)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise DataFileError(path, "not a macrolab demonstration (no 'macrolab' metadata)")
    columns = list(meta["observation_columns"])
    names = tuple(meta["movement_names"])
    dt_ms = int(meta["dt_ms"])
    races = []
    for info, episode in zip(meta["races"], dataset.iterate_episodes(), strict=True):
        n = len(episode.actions)
        states = {}
        if columns != [TIME_OBSERVATION]:
            states = {c: np.asarray(episode.observations[1:, j], np.float64)
                      for j, c in enumerate(columns)}  # fmt: skip
        lap = episode.infos.get("lap") if isinstance(episode.infos, dict) else None
        races.append(
            RaceLog(
                t_ms=np.arange(n, dtype=np.int64) * dt_ms,
                movements=np.asarray(episode.actions, np.float32),
                states=states,
                lap=None if lap is None else np.asarray(lap[1:], np.int32),
                start={k: float(v) for k, v in dict(info["start"]).items()},
                lap_times_s=[float(t) for t in info["lap_times_s"]],
                finished=bool(info["finished"]),
                off_track=bool(info["off_track"]),
                movement_names=names,
                dt_ms=dt_ms,
            )
        )
    return DemoSet(races, dict(meta["metadata"]))


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m macrolab.demonstrations.minari_io export|import``: see the module doc."""
    from macrolab.demonstrations.demofile import load_demo
    from macrolab.errors import exit_on_user_error

    parser = argparse.ArgumentParser(prog="python -m macrolab.demonstrations.minari_io")
    sub = parser.add_subparsers(dest="command", required=True)
    export = sub.add_parser("export", help="demo file -> Minari dataset")
    export.add_argument("demo", type=Path)
    export.add_argument("root", type=Path, help="the datasets root (MINARI_DATASETS_PATH)")
    export.add_argument("--id", default=None, help="dataset id (default macrolab/<track>/...)")
    back = sub.add_parser("import", help="Minari dataset -> demo file")
    back.add_argument("root", type=Path)
    back.add_argument("id")
    back.add_argument("demo", type=Path, help="the demo file to write (.csv.gz)")
    args = parser.parse_args(argv)

    def go() -> None:
        if args.command == "export":
            path = to_minari(load_demo(args.demo), args.root, args.id)
            print(f"wrote {path}")
        else:
            print(f"wrote {from_minari(args.root, args.id).save(args.demo)}")

    exit_on_user_error(go)()


if __name__ == "__main__":
    main(sys.argv[1:])
