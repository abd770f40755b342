"""The learnt policy as an MLflow pyfunc model: logged to a real store, loaded back with
``mlflow.pyfunc.load_model``, it picks the greedy policy's macro from the state features."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from macrolab import registry
from macrolab.execution.training import episode_seed, train
from macrolab.experiment.policy_model import save_policy_model
from macrolab.experiment.tracking import JobTracker
from macrolab.files import resolve_package_path

HUMAN = "pkg://macrolab.conf/macro_libraries/human_table1.yaml"


def _composed(overrides: list[str]):
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            cfg = compose("train", overrides)
    finally:
        GlobalHydra.instance().clear()
    return OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("tilings", [1, 3])
def test_logged_policy_predicts_the_greedy_macro(tmp_path, mlflow_uri, monkeypatch, tilings):
    import mlflow.pyfunc

    cfg = _composed([f"library={HUMAN}", "simulator.end_m=120", f"discretiser.tilings={tilings}",
                     "training.episodes=150", "training.eval_every=150", "training.progress=false"])  # fmt: skip
    env = registry.build("simulator", cfg["simulator"])
    result = train(simulator=env, discretiser=cfg["discretiser"], reward=cfg["reward"],
                   learner=cfg["learner"], training=cfg["training"], library=resolve_package_path(HUMAN),
                   seed=0)  # fmt: skip
    features = tuple(env.unwrapped.feature_names)
    with JobTracker(mlflow_uri, "policy", system_metrics=False) as tracker:
        model = save_policy_model(tmp_path, q=result.q, discretiser=result.discretiser,
                                  feature_names=features, library_path=None)  # fmt: skip
        tracker.log_artifact(model, "policy")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", mlflow_uri)
    policy = mlflow.pyfunc.load_model(f"runs:/{tracker.run_id}/policy")

    # the learner the training built, holding the learnt table
    disc = result.discretiser
    learner = registry.build("learner", cfg["learner"], n_states=result.q.shape[0],
                             n_macros=result.q.shape[1])  # fmt: skip
    if tilings > 1:
        learner.use_tilings(tilings, int(disc.n_tile_states))
    learner.load_state_dict({"q": result.q, "visits": result.visits})

    # observations near the start, where training went: the greedy run's first one, then ticks
    # of random inputs from it
    rng = np.random.default_rng(1)
    observation, _ = env.reset(seed=episode_seed(0, result.episodes))
    observations = [observation]
    for _ in range(300):
        observation, *_ = env.step(env.action_space.sample())
        observations.append(observation)
    frame = pd.DataFrame(np.asarray(observations), columns=list(features))
    chosen = policy.predict(frame)
    assert chosen.dtype == np.int64 and chosen.shape == (len(observations),)
    assert chosen[0] == result.final.macros[0]  # the greedy evaluation's first choice
    unique = 0
    for row, macro in zip(observations, chosen, strict=True):
        values = learner.values(int(disc(row)))
        best = np.flatnonzero(values == values.max())
        assert macro in best
        if len(best) == 1:
            unique += 1
            assert macro == learner.greedy(int(disc(row)), rng)
    assert unique >= 20  # learnt states, not only ties among untried macros
    with pytest.raises(Exception, match="missing inputs"):  # the signature names the features
        policy.predict(frame.drop(columns=[features[0]]))
