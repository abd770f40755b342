"""Work done once per distinct input: a cached demonstration is read, never driven or rewritten;
Fig. 4 is drawn once per library."""

from __future__ import annotations

import numpy as np
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from macrolab.config import to_container
from macrolab.experiment import pipeline


def _settings(tmp_path):
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["demonstrator.races=1", "demonstrator.laps=1",
                                           f"paths.root_dir={tmp_path}",
                                           f"paths.output_dir={tmp_path}/job"])  # fmt: skip
    GlobalHydra.instance().clear()
    settings = to_container(cfg)
    settings.pop("hydra", None)
    return settings


def test_a_cached_demonstration_is_read_not_rewritten(tmp_path):
    settings = _settings(tmp_path)
    cache = tmp_path / "cache"
    first = pipeline.demonstrations(settings, cache, progress=False)
    folder = cache / "demonstrations" / pipeline.demonstration_key(settings)
    assert (folder / pipeline.DEMONSTRATION_DONE).is_file()
    stamps = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    again = pipeline.demonstrations(settings, cache, progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == stamps  # nothing written
    # what collecting it again returns, to the bit
    assert np.array_equal(first.primitives.movements, again.primitives.movements)
    assert np.array_equal(first.primitives.duration_ms, again.primitives.duration_ms)
    assert np.array_equal(first.primitives.race, again.primitives.race)
    assert len(first.demo.races) == len(again.demo.races) == 1
    assert np.array_equal(first.demo.races[0].x, again.demo.races[0].x)
    assert first.demo.metadata == again.demo.metadata


def test_fig4_is_drawn_once_per_library(tmp_path):
    from macrolab.experiment.human_macros import table1_library

    library = table1_library()
    cache = tmp_path / "cache"
    for seed in range(2):
        out = tmp_path / f"job{seed}" / "fig4.png"
        out.parent.mkdir()
        pipeline.macro_figure(library, out, cache, title="Fig. 4: human")
        assert out.stat().st_size > 1000
    (drawn,) = (cache / "figures").glob("fig4_*.png")
    assert drawn.read_bytes() == (tmp_path / "job1" / "fig4.png").read_bytes()
