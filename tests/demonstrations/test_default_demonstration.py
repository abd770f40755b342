"""The main job's demonstration of E-Track 5 is pinned to the bit.

docs/tracks.md and docs/demonstrations.md say that driver and schema changes leave E-Track 5's
default demonstration (10 races x 2 laps, demo seed 0, as ``macrolab`` records it) unchanged:
this records it from the composed main config and checks the primitive CSV's SHA-256. A change
that moves it must say why, and update the hash here and in those docs.
"""

from __future__ import annotations

import hashlib

from hydra import compose, initialize_config_module

from macrolab.demonstrations.collect import collect_demonstrations

#: SHA-256 of ``primitives.csv`` of E-Track 5's default demonstration (4,318 primitives)
E_TRACK_5_PRIMITIVES_SHA256 = "65d6c07e07228c37818092b169d1e308b40a0cd176d73791f415e25081c5a5be"


def test_e_track_5s_default_demonstration_is_unchanged(tmp_path):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="config")
    collect_demonstrations(
        cfg.simulator, cfg.demonstrator, cfg.segmentation, cfg.demo_seed, tmp_path, progress=False
    )
    digest = hashlib.sha256((tmp_path / "primitives.csv").read_bytes()).hexdigest()
    assert digest == E_TRACK_5_PRIMITIVES_SHA256
