"""``macrolab-generate`` and ``macrolab-train`` record an MLflow run when asked (tracking=sqlite),
in the main job's database, and nothing when not (the default)."""

from __future__ import annotations

import math

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from macrolab.experiment import tracking

HUMAN = "pkg://macrolab.conf/macro_libraries/human_table1.yaml"


def _composed(name, overrides):
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            return compose(config_name=name, overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


def test_train_and_generate_track_when_asked(tmp_path, monkeypatch):
    from macrolab.apps import generate, train

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MACROLAB_ROOT", raising=False)
    short = ["simulator.end_m=120", "training.episodes=30", "training.eval_every=30",
             "training.progress=false", f"library={HUMAN}"]  # fmt: skip
    train.run(_composed("train", short), tmp_path / "untracked", echo=lambda _: None)
    assert not (tmp_path / "outputs").exists()  # off by default: no database
    lines: list[str] = []
    train.run(_composed("train", [*short, "tracking=sqlite"]), tmp_path / "t", echo=lines.append)
    uri = tracking.sqlite_uri(tmp_path / "outputs" / "mlflow.db")
    client = tracking.client(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("train").experiment_id])
    assert run.data.tags[tracking.RUN_KIND_TAG] == "train" and run.info.status == "FINISHED"
    assert run.data.params["training.episodes"] == "30"
    assert all(math.isfinite(v) for v in run.data.metrics.values())
    assert tracking.EVAL_COMPLETED in run.data.metrics and "train/ticks" in run.data.metrics
    assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {"policy", "training"}
    assert any(run.info.run_id in line for line in lines)

    settings = generate.settings_from_config(
        _composed("generate", ["k=5", f"output={tmp_path / 'g'}", "tracking=sqlite"])
    )
    generate.run(settings, settings.output, echo=lambda _: None)
    (made,) = client.search_runs([client.get_experiment_by_name("generate").experiment_id])
    assert made.data.metrics["macros/selected"] == 5
    assert made.inputs.dataset_inputs[0].dataset.source_type == "local"
    assert {a.path for a in client.list_artifacts(made.info.run_id, "macros")} == {
        "macros/macro_library.json"
    }
