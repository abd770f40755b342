"""The main job's configs compose as a user would call them (initialize + compose)."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from macrolab.experiment.human_macros import shipped_library_path
from macrolab.experiment.pipeline import checked_settings
from macrolab.files import resolve_package_path

SWEEPS = (
    "k",
    "eps_duration",
    "selector",
    "distance",
    "learner",
    "exploration",
    "demonstrator_skill",
    "demo_seed",
    "max_duration",
    "guide",
)


@pytest.fixture
def compose_main():
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):

        def _compose(*overrides: str):
            return compose("config", overrides=list(overrides), return_hydra_config=True)

        yield _compose
    GlobalHydra.instance().clear()


def _count(sweep_value) -> int:
    """How many values a sweep override names (``a,b,c`` or ``range(start,stop)``)."""
    text = str(sweep_value)
    if text.startswith("range("):
        return len(range(*(int(x) for x in text[len("range(") : -1].split(","))))
    return len(text.split(","))


def _job(cfg):
    job = OmegaConf.to_container(cfg, resolve=False)
    job.pop("hydra")
    return job


def test_main_job_defaults_are_a_quick_multirun_of_both_arms(compose_main):
    cfg = compose_main()
    assert str(cfg.hydra.mode).endswith("MULTIRUN")
    assert cfg.hydra.sweeper.params.macros == "human_table1,pbd"
    assert _count(cfg.hydra.sweeper.params.seed) == 5
    assert "joblib" in cfg.hydra.launcher._target_ and cfg.hydra.launcher.n_jobs == 2
    assert cfg.hydra.callbacks.macrolab_tracking._target_.endswith("TrackingCallback")
    assert cfg.k == 40 and cfg.eps_duration_ms == 1500 and cfg.macros.arm == "pbd"
    assert cfg.macros.k == 40  # the short override reaches the PbD arm
    assert cfg.training.episodes == 8000  # fewer is not faithful (docs/experiment.md)
    # E-Track 5's own default section (conf/tracks/e_track_5.yaml): 0 -> 390 m
    assert cfg.simulator.section == "default" and cfg.simulator.end_m is None
    from macrolab.simulators.common import track_section
    from macrolab.tracks import load_track

    assert track_section(load_track(cfg.simulator.track), "default", 0.0, None, 1) == (
        0.0,
        390.0,
        390.0,
    )
    job = _job(cfg)
    job["paths"]["root_dir"] = "/x"
    job["paths"]["output_dir"] = "/x/out"
    checked_settings(OmegaConf.to_container(OmegaConf.create(job), resolve=True))


def test_short_overrides(compose_main):
    cfg = compose_main("k=12", "eps_duration_ms=900", "seed=4")
    assert cfg.macros.k == 12 and cfg.macros.eps_duration_ms == 900 and cfg.seed == 4


def test_paper_experiment(compose_main):
    cfg = compose_main("experiment=paper")
    assert cfg.tracking.experiment == "paper"
    assert cfg.training.episodes == 8000
    assert cfg.demonstrator.races == 10 and cfg.demonstrator.laps == 2
    assert cfg.selector.name == "maximin" and cfg.distance.name == "diff" and cfg.k == 40
    assert cfg.learner.name == "monte_carlo"
    assert cfg.simulator.track == "e_track_5"
    assert cfg.hydra.sweeper.params.macros == "human_table1,pbd"
    assert _count(cfg.hydra.sweeper.params.seed) == 10
    assert "joblib" in cfg.hydra.launcher._target_


def test_guided_paper_experiment_is_the_untuned_paper_experiment_plus_the_guide(compose_main):
    # paper_guided's figures were measured on the setting before the equal tuning budget
    paper, guided = (
        _job(compose_main("experiment=paper_untuned")),
        _job(compose_main("experiment=paper_guided")),
    )
    assert paper["training"]["guide_share"] == 0.0 and guided["training"]["guide_share"] == 0.05
    assert guided["tracking"]["experiment"] == "paper-guided"
    for job in (paper, guided):
        for key in ("training", "tracking", "description"):
            job.pop(key)
    assert paper == guided
    assert compose_main("experiment=paper_guided").hydra.sweeper.params.seed == "range(0,10)"


@pytest.mark.parametrize("name", ["human_table1", "pbd", "file"])
def test_macros_group(compose_main, name):
    cfg = compose_main(f"macros={name}")
    assert cfg.arm == cfg.macros.arm
    if name == "human_table1":
        assert resolve_package_path(cfg.macros.path) == shipped_library_path()


@pytest.mark.parametrize("sweep", SWEEPS)
def test_sweeps_compose_on_both_experiments(compose_main, sweep):
    for base in ([], ["experiment=paper"]):
        cfg = compose_main(*base, f"sweep={sweep}")
        assert cfg.tracking.experiment.startswith("sweep-")
        params = cfg.hydra.sweeper.params
        assert "seed" in params and len(params) >= 3


def test_submitit_and_server_tracking_compose(compose_main):
    cfg = compose_main("hydra/launcher=submitit_local", "tracking=server", "experiment=paper")
    assert "submitit" in cfg.hydra.launcher._target_
    assert cfg.tracking.uri.startswith("http")
    slurm = compose_main("hydra/launcher=submitit_slurm", "experiment=paper")
    assert "SlurmLauncher" in slurm.hydra.launcher._target_


def test_misspelt_key_is_one_line_error():
    from macrolab.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown key 'sed'"):
        checked_settings({"sed": 1})


def test_demonstration_cache_key_follows_what_the_demonstrator_drives(compose_main):
    """Whole laps ignore the section; ``laps: null`` drives the section, so it is in the key."""
    from macrolab.experiment.pipeline import demonstration_key

    def key(*overrides: str) -> str:
        cfg = compose_main(*overrides)
        return demonstration_key(
            {k: cfg[k] for k in ("simulator", "demonstrator", "segmentation", "demo_seed")}
        )

    assert key("simulator.end_m=390") == key("simulator.end_m=810")  # laps: 2
    assert key("simulator.end_m=390") != key("demonstrator.laps=1")
    on_section = ("demonstrator.laps=null", "demonstrator.races=2")
    assert key(*on_section, "simulator.end_m=390") != key(*on_section, "simulator.end_m=810")


@pytest.mark.parametrize(
    "override, kind",
    [
        ("reward=time_only", "reward"),
        ("discretiser=kmeans_vq", "discretiser"),  # macrolab-tslib's, the example plugin
        ("learner=monte_carlo", "learner"),
    ],
)
def test_the_main_jobs_tuned_values_apply_only_to_the_choices_they_are_for(
    compose_main, override, kind
):
    """conf/tuned/<kind>/<choice>.yaml: any other choice, such as a plugin's, keeps its own
    keys, so it composes and passes its config check on the main job."""
    from macrolab import registry

    if override == "discretiser=kmeans_vq" and "kmeans_vq" not in registry.registry(kind):
        pytest.skip("macrolab-tslib is not installed")
    node = OmegaConf.to_container(compose_main(override)[kind], resolve=True)
    from macrolab.protocols import CONTEXT_PARAMETERS

    registry.check_config(kind, node, supplied=CONTEXT_PARAMETERS[kind])
    tuned = {"reward": "off_track_penalty", "discretiser": "tilings", "learner": "gamma"}[kind]
    if override == "learner=monte_carlo":
        assert node[tuned] == 0.99  # the main job's value for the built-in it tunes
    else:
        assert node.get(tuned) != {"reward": 25.0, "discretiser": 4}[kind]


def test_main_job_refuses_a_simulator_without_a_track_before_any_run(
    compose_main, scratch_registry, tmp_path, monkeypatch
):
    from macrolab.errors import ConfigError
    from macrolab.experiment.pipeline import run_job

    from ..execution.corridor import Corridor

    scratch_registry.register("simulator", "_test_corridor")(lambda **_: Corridor())
    monkeypatch.chdir(tmp_path)
    cfg = compose_main(
        "simulator.name=_test_corridor",
        f"paths.root_dir={tmp_path}",
        f"paths.output_dir={tmp_path}",
    )
    with pytest.raises(ConfigError, match="simulator '_test_corridor' has no track or section"):
        run_job(OmegaConf.create(_job(cfg)))
    assert not (tmp_path / "outputs" / "mlflow.db").exists()  # no MLflow run was opened
