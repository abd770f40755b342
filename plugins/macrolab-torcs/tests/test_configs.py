"""The plugin's configs and errors as a user meets them; none of these needs TORCS itself."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import pytest
from hydra import compose, initialize_config_module
from macrolab import registry
from macrolab.config import to_container
from macrolab.errors import ConfigError
from omegaconf import OmegaConf

from macrolab_torcs.env import make_env
from macrolab_torcs.installation import TorcsMissing, find_installation


def compose_main(*overrides: str):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_simulator_torcs_is_a_group_choice_and_a_gymnasium_id():
    cfg = compose_main("simulator=torcs")
    assert cfg.simulator.name == "torcs"
    assert cfg.simulator.section == "default"  # the main job's section applies to TORCS too
    registry.check_config("simulator", to_container(cfg.simulator))
    assert registry.get("simulator", "torcs").provider == "macrolab-torcs"
    assert "macrolab/Torcs-v0" in gymnasium.registry


def test_paper_torcs_composes_with_its_documented_size():
    cfg = compose_main("experiment=paper_torcs")
    assert cfg.simulator.name == "torcs"
    assert cfg.simulator.section == "default" and cfg.simulator.end_m is None
    assert cfg.tracking.experiment == "paper_torcs"
    assert cfg.training.episodes == 4000
    assert cfg.learner.epsilon_decay_episodes == 3000
    sweep = cfg.hydra.sweeper.params if "hydra" in cfg else None
    assert sweep is None or "macros" in sweep
    # resumable: a fixed sweep folder, each job's own checkpoint, kept when finished
    assert cfg.training.keep_checkpoint is True
    assert OmegaConf.to_container(cfg.training)["resume"].startswith("${macrolab_torcs_checkpoint:")
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        hydra = compose("config", ["experiment=paper_torcs"], return_hydra_config=True).hydra
    assert "${now:" not in OmegaConf.to_container(hydra.sweep)["dir"]
    assert "macrolab_torcs_continue" in hydra.callbacks


def test_paper_torcs_full_is_experiment_paper_on_torcs_made_resumable():
    full = OmegaConf.to_container(compose_main("experiment=paper_torcs_full"))
    paper = OmegaConf.to_container(compose_main("experiment=paper", "simulator=torcs"))
    differ = {
        (section, key)
        for section in paper
        for key in (paper[section] if isinstance(paper[section], dict) else [None])
        if (paper[section].get(key) if key else paper[section])
        != (full[section].get(key) if key else full[section])
    }
    assert differ == {("description", None), ("tracking", "experiment"),
                      ("training", "checkpoint_every"), ("training", "keep_checkpoint"),
                      ("training", "resume"), ("evaluation", "beam_search")}  # fmt: skip
    assert full["training"]["episodes"] == 8000 and full["simulator"]["name"] == "torcs"
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        hydra = compose("config", ["experiment=paper_torcs_full"], return_hydra_config=True).hydra
    assert OmegaConf.to_container(hydra.sweep)["dir"].endswith("/multirun/paper_torcs_full")
    assert "macrolab_torcs_continue" in hydra.callbacks
    assert OmegaConf.to_container(hydra.sweeper.params) == {"macros": "human_table1,pbd",
                                                            "seed": "range(0,10)"}  # fmt: skip


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("start_speed_mps", 5.0, "simulator.start_speed_mps: TORCS's starting grid"),
        ("start_lateral_m", 1.0, "simulator.start_lateral_m: TORCS's starting grid"),
        ("start_noise_std", {"lateral_m": 0.5}, "simulator.start_noise_std"),
        ("render_mode", "human", "simulator.render_mode: the torcs simulator runs TORCS"),
        ("laps", 0, "simulator.laps must be a whole number >= 1"),
    ],
)
def test_bad_values_are_one_line_before_torcs_starts(key, value, message):
    config = {"end_m": None} if key == "laps" else {}
    with pytest.raises(ConfigError, match=message):
        make_env(**{**config, key: value})  # the registered factory: noise keys too


def test_missing_torcs_names_what_is_missing(monkeypatch, tmp_path):
    monkeypatch.setenv("MACROLAB_TORCS_LIB_DIR", str(tmp_path / "nowhere"))
    with pytest.raises(TorcsMissing, match="TORCS is not installed: no torcs-bin"):
        find_installation()
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "torcs-bin").write_text("")
    monkeypatch.setenv("MACROLAB_TORCS_LIB_DIR", str(tmp_path / "lib"))
    monkeypatch.setenv("MACROLAB_TORCS_DATA_DIR", str(tmp_path / "data"))
    with pytest.raises(TorcsMissing, match=r"torcs-data\) is not installed"):
        find_installation()
    (tmp_path / "data" / "tracks").mkdir(parents=True)
    with pytest.raises(TorcsMissing, match="the macrolab_scr robot is not installed"):
        find_installation()


def test_the_main_job_stops_with_one_line_on_a_bad_torcs_value(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "macrolab.apps.main",
            "simulator=torcs",
            "simulator.start_speed_mps=3",
            "hydra.mode=RUN",
            f"paths.root_dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr[-2000:]
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("error: simulator.start_speed_mps: TORCS's starting grid")
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "outputs" / "runs").exists() or not any(
        (tmp_path / "outputs" / "runs").rglob("result.json")
    )
