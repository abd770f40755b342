"""The plugin's configs as a user reaches them: group names on macrolab's own apps.

Nothing here puts the plugin on a search path by hand: ``pip install`` registered its two entry
points, macrolab's Hydra search-path plugin adds ``pkg://macrolab_tslib.conf``, and
``distance=tslib_dtw`` just works.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from macrolab import registry
from macrolab.config import to_container
from macrolab.generation.stage import generate_library


def run_app(module: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", module, *overrides],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_configs_compose_by_group_name() -> None:
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose(
            "generate",
            overrides=[
                "distance=tslib_dtw",
                "distance.psi_ticks=2",
                "selector=medoid_kcenter",
                "selector.sample_size=8",
            ],
        )
        train = compose(
            "train", overrides=["discretiser=kmeans_vq", "library=x.json", "discretiser.n_states=9"]
        )
    assert to_container(cfg.distance) == {
        "name": "tslib_dtw",
        "window_ticks": None,
        "psi_ticks": 2,
        "penalty": 0.0,
        "parallel": False,
    }
    assert to_container(cfg.selector) == {
        "name": "medoid_kcenter",
        "sample_size": 8,
        "progress": False,
    }
    assert train.discretiser.name == "kmeans_vq" and train.discretiser.n_states == 9
    for kind, node in (("distance", cfg.distance), ("selector", cfg.selector)):
        registry.check_config(kind, to_container(node))
    registry.check_config(
        "discretiser", to_container(train.discretiser), supplied={"feature_names"}
    )


def test_generation_stage_with_plugin_components(primitives) -> None:
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        cfg = compose("generate", overrides=["distance=tslib_dtw", "selector=medoid_kcenter"])
    result = generate_library(
        primitives,
        k=6,
        eps_duration_ms=600,
        distance=to_container(cfg.distance),
        selector=to_container(cfg.selector),
        seed=1,
    )
    assert len(result.library.macros) == 6
    assert result.library.metadata["distance"]["name"] == "tslib_dtw"
    assert result.library.metadata["selector_info"]["sample_size"] == 32
    again = generate_library(
        primitives,
        k=6,
        eps_duration_ms=600,
        distance=to_container(cfg.distance),
        selector=to_container(cfg.selector),
        seed=1,
    )
    assert np.array_equal(result.indices, again.indices)


def test_macrolab_generate_runs_with_plugin_overrides(tmp_path: Path) -> None:
    """The config-only run CI relies on: the bundled example, plugin distance and selector."""
    result = run_app(
        "macrolab.apps.generate",
        "distance=tslib_dtw",
        "selector=medoid_kcenter",
        "k=8",
        f"output={tmp_path / 'out'}",
        "figure_file=null",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "by medoid_kcenter over tslib_dtw" in result.stdout
    library = json.loads((tmp_path / "out" / "macro_library.json").read_text())
    assert library["metadata"]["distance"]["name"] == "tslib_dtw"
    assert len(library["macros"]) == 8


def test_a_misspelt_plugin_key_stops_with_one_line(tmp_path: Path) -> None:
    result = run_app(
        "macrolab.apps.generate", "distance=tslib_dtw", "+distance.psi=3", cwd=tmp_path
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: distance.tslib_dtw: unknown key 'psi'; accepted keys: "
        "parallel, penalty, psi_ticks, window_ticks"
    ]
    assert not any(tmp_path.iterdir())  # nothing written


def test_macrolab_train_with_the_plugin_discretiser(tmp_path: Path) -> None:
    result = run_app(
        "macrolab.apps.train",
        "simulator=highway_racetrack",
        "discretiser=kmeans_vq",
        "discretiser.n_states=6",
        "discretiser.fit_episodes=8",
        "library=pkg://macrolab.conf/macro_libraries/human_table1.yaml",
        "training.episodes=2",
        "training.eval_every=2",
        "training.progress=false",
        f"output={tmp_path / 'out'}",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "generic path" in result.stdout
    evaluation = json.loads((tmp_path / "out" / "evaluation.json").read_text())
    assert evaluation["n_states"] == 6
    assert evaluation["discretiser"]["features"][0] == "progress_m"


@pytest.mark.slow
def test_main_job_tracks_plugin_components_in_mlflow(tmp_path: Path) -> None:
    """One job of the paper's comparison with the plugin's distance and selector, into MLflow."""
    import mlflow

    outputs = tmp_path / "outputs"
    result = run_app(
        "macrolab.apps.main",
        "hydra.mode=RUN",
        "macros=pbd",
        "distance=tslib_dtw",
        "selector=medoid_kcenter",
        "demonstrator.races=1",
        "demonstrator.laps=1",
        "k=8",
        "evaluation.beam_search.enabled=false",
        "training.episodes=10",
        "training.eval_every=10",
        f"paths.outputs_dir={outputs}",
        "tracking.experiment=plugin-test",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Computing distances" not in result.stdout + result.stderr  # dtaidistance kept quiet
    client = mlflow.MlflowClient(f"sqlite:///{outputs / 'mlflow.db'}")
    experiment = client.get_experiment_by_name("plugin-test-single")  # a RUN-mode job's own
    runs = client.search_runs(
        [experiment.experiment_id], filter_string="tags.distance = 'tslib_dtw'"
    )
    assert len(runs) == 1
    run = runs[0]
    assert run.data.tags["selector"] == "medoid_kcenter"
    assert run.data.params["distance.psi_ticks"] == "0"
    assert run.data.params["selector.sample_size"] == "32"
