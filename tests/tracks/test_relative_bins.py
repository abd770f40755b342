"""State bins relative to the track: exactly today's on E-Track 5, scaled on other tracks."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.simulators.common import track_scales


def _grid(env):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="train", overrides=["library=x"])
    base = env.unwrapped
    return registry.build(
        "discretiser",
        cfg.discretiser,
        feature_names=base.feature_names,
        section_length_m=base.section_length_m,
        track_scales=track_scales(env),
    )


def test_e_track_5_bins_are_exactly_the_written_edges() -> None:
    env = registry.build("simulator", {"name": "track_driving", "section": "default"})
    assert track_scales(env) == {"half_width": 1.0, "corner_speed": 1.0}
    grid = _grid(env)
    spec = grid.spec()
    assert spec["lateral_m"] == [-6.0, -2.0, 2.0, 6.0]
    assert spec["speed_mps"] == [15.0, 25.0, 32.0, 40.0]
    env.close()


def test_narrow_tight_track_scales_its_bins(tmp_path) -> None:
    """A 10 m-wide track whose first corner is R25: lateral edges halve, speed edges by
    sqrt(25 / 100) = 0.5."""
    path = tmp_path / "narrow.yaml"
    path.write_text(
        "width_m: 10\n"
        "segments:\n"
        "  - {name: s1, type: str, length_m: 200}\n"
        "  - {name: t1, type: lft, radius_m: 25, arc_deg: 180}\n"
        "  - {name: s2, type: str, length_m: 200}\n"
        "  - {name: t2, type: lft, radius_m: 25, arc_deg: 180}\n"
    )
    env = registry.build(
        "simulator", {"name": "track_driving", "track": str(path), "section": "default"}
    )
    scales = track_scales(env)
    assert scales["half_width"] == 0.5 and scales["corner_speed"] == pytest.approx(0.5)
    spec = _grid(env).spec()
    assert spec["lateral_m"] == [-3.0, -1.0, 1.0, 3.0]
    assert np.allclose(spec["speed_mps"], [7.5, 12.5, 16.0, 20.0])
    env.close()


def test_track_relative_spec_without_a_track_is_one_line() -> None:
    with pytest.raises(ConfigError, match="needs a simulator with a macrolab track"):
        registry.build(
            "discretiser",
            {"name": "grid", "features": {"lateral_m": {"edges": [-1, 1], "scale": "half_width"}}},
            feature_names=["lateral_m"],
        )
