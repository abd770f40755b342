"""kmeans_vq on observations of a real simulator: protocol, nearest centroid, resume, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.protocols import FittedDiscretiser, check_discretiser

FEATURES = ["progress_m", "lateral_m", "heading_error_rad", "speed_mps"]


@pytest.fixture(scope="module")
def env():
    simulator = registry.build("simulator", {"name": "highway_racetrack"})
    yield simulator
    simulator.close()


@pytest.fixture(scope="module")
def observations(env) -> np.ndarray:
    """Per-tick observations of three short drives with different steering."""
    rows = []
    for seed, steer in ((0, 0.0), (1, 0.3), (2, -0.3)):
        observation, _ = env.reset(seed=seed)
        rows.append(observation)
        for _ in range(80):
            observation, _, terminated, truncated, _ = env.step(
                np.array([steer, 0.6, 0.0], np.float32)
            )
            rows.append(observation)
            if terminated or truncated:
                break
    return np.array(rows, dtype=np.float64)


def build(env, **params):
    return registry.build(
        "discretiser",
        {"name": "kmeans_vq", "features": FEATURES, **params},
        feature_names=env.unwrapped.feature_names,
    )


def samples_of(env, observations: np.ndarray) -> dict[str, np.ndarray]:
    names = list(env.unwrapped.feature_names)
    return {name: observations[:, names.index(name)] for name in FEATURES}


def test_fitted_discretiser_follows_the_protocol(env, observations) -> None:
    disc = build(env, n_states=6)
    assert isinstance(disc, FittedDiscretiser) and disc.needs_fit
    disc.fit(samples_of(env, observations))
    assert not disc.needs_fit
    states = check_discretiser(disc, observations)
    assert len(set(states.tolist())) > 1


def test_state_is_the_nearest_centroid(env, observations) -> None:
    disc = build(env, n_states=5)
    disc.fit(samples_of(env, observations))
    for observation in observations[::7]:
        centres = np.array([list(disc.describe(s).values()) for s in range(disc.n_states)])
        scaled = (centres - disc.mean) / disc.std
        x = (observation[disc.feature_index] - disc.mean) / disc.std
        assert disc(observation) == int(np.argmin(((scaled - x) ** 2).sum(axis=1)))


def test_same_seed_same_fit_and_spec_resumes_identically(env, observations) -> None:
    first, second = build(env, n_states=6, seed=4), build(env, n_states=6, seed=4)
    first.fit(samples_of(env, observations))
    second.fit(samples_of(env, observations))
    np.testing.assert_array_equal(first.centroids, second.centroids)
    resumed = build(env, n_states=6, seed=4)
    resumed.load_spec(json.loads(json.dumps(first.spec())))
    assert not resumed.needs_fit
    assert [resumed(o) for o in observations] == [first(o) for o in observations]


def test_unknown_feature_names_the_simulator_features(env) -> None:
    with pytest.raises(ConfigError, match="'lateral' is not an observation feature.*lateral_m"):
        registry.build(
            "discretiser",
            {"name": "kmeans_vq", "features": ["lateral"]},
            feature_names=env.unwrapped.feature_names,
        )


def test_too_few_samples_for_the_states_is_one_line(env, observations) -> None:
    disc = build(env, n_states=10_000)
    with pytest.raises(ConfigError, match="distinct sample points for n_states=10000"):
        disc.fit(samples_of(env, observations))


def test_checkpoint_of_another_shape_is_refused(env, observations) -> None:
    disc = build(env, n_states=4)
    disc.fit(samples_of(env, observations))
    with pytest.raises(ConfigError, match="checkpoint has 4 centroids, config says n_states=5"):
        build(env, n_states=5).load_spec(disc.spec())
