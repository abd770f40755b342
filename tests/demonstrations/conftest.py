"""Small real inputs for the demonstration tests: the built-in simulator on short courses."""

from __future__ import annotations

import pytest

from macrolab.config import to_container


def simulator_node(**overrides):
    """The shipped track_driving config (as a user composes it), with overrides."""
    from hydra import compose, initialize_config_module

    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(config_name="record", overrides=["demonstrator=scripted"])
    node = to_container(cfg.simulator)
    node.update(overrides)
    return node


@pytest.fixture(scope="session")
def track_driving_cfg():
    return simulator_node()


@pytest.fixture(scope="session")
def one_lap_demo(tmp_path_factory, track_driving_cfg):
    """One scripted race of one lap of E-Track 5, collected into a folder (about a second)."""
    from macrolab.demonstrations.collect import collect_demonstrations

    out = tmp_path_factory.mktemp("one_lap")
    return collect_demonstrations(
        track_driving_cfg,
        {"name": "scripted", "races": 1, "laps": 1},
        None,
        seed=3,
        out_dir=out,
        progress=False,
    )
