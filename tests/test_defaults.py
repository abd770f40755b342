"""One set of defaults: macrolab-train learns with the main job's settings."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from macrolab.execution.training import RESULT_NEUTRAL_KEYS


def composed(app: str, *overrides: str) -> dict:
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            return OmegaConf.to_container(compose(app, list(overrides)), resolve=False)
    finally:
        GlobalHydra.instance().clear()


@pytest.mark.parametrize(
    "choices",
    [(), ("discretiser=quantile",), ("learner=q_learning",), ("reward=section_time",)],
    ids=["defaults", "quantile", "q_learning", "section_time"],
)
def test_train_composes_what_the_main_job_trains_with(choices):
    train = composed("train", "library=x.json", "simulator.section=default", *choices)
    main = composed("config", *choices)
    for group in ("simulator", "discretiser", "reward", "learner"):
        assert train[group] == main[group], group
    # the section is the simulator's own unless given (highway_racetrack has no named sections)
    assert composed("train", "library=x.json")["simulator"]["end_m"] is None
    learning = {k: v for k, v in main["training"].items() if k not in RESULT_NEUTRAL_KEYS}
    assert {k: train["training"][k] for k in learning} == learning
    assert train["seed"] == main["seed"]
