"""The bundled example primitive CSV, and how to make it again.

``macrolab/data/examples/e_track_5_scripted_race.csv`` is one race (two laps of E-Track 5)
driven by macrolab's scripted human-like demonstrator on the built-in ``track_driving``
simulator, segmented into primitive actions: the main job's demonstration settings with one race
and ``demo_seed`` 0. ``macrolab-generate`` uses it when ``input`` is null, so the generation
stage can be tried without recording anything. Regenerate it (after changing the demonstrator,
say) with::

    python -m macrolab.generation.examples [output.csv]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from macrolab.primitive_csv import read_primitive_csv, write_primitive_csv

EXAMPLE_NAME = "e_track_5_scripted_race.csv"
EXAMPLE_RESOURCE = f"data/examples/{EXAMPLE_NAME}"


def record_example(path: str | Path, *, races: int = 1, seed: int = 0) -> Path:
    """Drive ``races`` scripted races with the main config's settings; write their primitives."""
    from hydra import compose, initialize_config_module

    from macrolab.demonstrations.collect import collect_demonstrations

    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"demonstrator.races={races}"])
    with tempfile.TemporaryDirectory() as scratch:
        collected = collect_demonstrations(
            cfg.simulator, cfg.demonstrator, cfg.segmentation, seed=seed, out_dir=scratch
        )
        primitives = read_primitive_csv(collected.primitives_path)
    write_primitive_csv(path, primitives)
    return Path(path)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    default = Path(__file__).resolve().parents[1] / EXAMPLE_RESOURCE
    path = record_example(args[0] if args else default)
    primitives = read_primitive_csv(path)
    print(f"{path}: {len(primitives)} primitives in {primitives.n_races} race(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
