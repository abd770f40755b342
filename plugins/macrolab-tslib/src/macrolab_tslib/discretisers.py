"""Discretiser ``kmeans_vq``: the state is the nearest of k centroids (vector quantisation).

A grid over F features has ``prod(bins)`` states, most of which the car never visits (it is
never 4 m off the centre line at full speed in a hairpin). Vector quantisation puts the k states
where the driving actually is: k-means over the standardised features of sample observations
(the demonstrator's own driving, or random-macro rollouts, exactly as the built-in ``quantile``
discretiser is fitted), then each observation maps to its nearest centroid.

It follows the discretiser protocol (:class:`macrolab.protocols.FittedDiscretiser`):
``n_states``, ``__call__(observation) -> int``, and the fitting hooks ``needs_fit``,
``demonstrations``, ``fit_episodes``, ``features``, ``fitted_bins``, ``fit(samples)``,
``spec()``, ``load_spec(spec)``. It has no
``grid_arrays()``, so training runs it on the generic (Python) executor path.

Reproducible: k-means++ seeding and Lloyd iterations draw from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from macrolab.errors import ConfigError
from macrolab.registry import register


class KMeansDiscretiser:
    """Nearest-centroid states over named observation features.

    Attributes:
        feature_names: every feature of the simulator's observation, in order.
        features: the features clustered on.
        feature_index: int64[F], their columns in the observation.
        n_states: k, the number of centroids.
        centroids: float64[k, F] in standardised units (None before :meth:`fit`).
        mean, std: float64[F], the standardisation fitted on the samples.
    """

    def __init__(
        self,
        *,
        features: Sequence[str],
        feature_names: Sequence[str],
        n_states: int,
        seed: int,
        iterations: int,
        demonstrations: str | None,
        fit_episodes: int,
    ) -> None:
        self.feature_names = tuple(feature_names)
        if not features:
            raise ConfigError("discretiser.kmeans_vq.features is empty; name at least one")
        unknown = [name for name in features if name not in self.feature_names]
        if unknown:
            raise ConfigError(
                f"discretiser.kmeans_vq.features: {unknown[0]!r} is not an observation feature "
                f"of the simulator; it has: {', '.join(self.feature_names)}"
            )
        if isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 1:
            raise ConfigError(
                f"discretiser.kmeans_vq.n_states must be a whole number >= 1, got {n_states!r}"
            )
        if iterations < 1:
            raise ConfigError(f"discretiser.kmeans_vq.iterations must be >= 1, got {iterations!r}")
        self.features = tuple(features)
        self.feature_index = np.asarray(
            [self.feature_names.index(name) for name in self.features], dtype=np.int64
        )
        self.n_states = int(n_states)
        self.seed = int(seed)
        self.iterations = int(iterations)
        self.demonstrations = demonstrations
        self.fit_episodes = int(fit_episodes)
        self.centroids: np.ndarray | None = None
        self.mean = np.zeros(len(self.features))
        self.std = np.ones(len(self.features))

    @property
    def fitted_bins(self) -> dict[str, int]:
        """The features fitted on samples (training loads these from a demonstration file)."""
        return {name: self.n_states for name in self.features}

    @property
    def needs_fit(self) -> bool:
        """True until :meth:`fit` or :meth:`load_spec` has set the centroids."""
        return self.centroids is None

    def fit(self, samples: Mapping[str, np.ndarray]) -> None:
        """Fit the centroids on sample observations, ``samples[feature] -> float[n]``.

        Rows with a non-finite value in any clustered feature are dropped. Fewer distinct
        sample points than ``n_states`` is an error: some states could never be reached.
        """
        try:
            columns = [np.asarray(samples[name], dtype=np.float64) for name in self.features]
        except KeyError as missing:
            raise ConfigError(f"discretiser.kmeans_vq: no samples of feature {missing}") from None
        if len({len(column) for column in columns}) != 1:
            raise ConfigError("discretiser.kmeans_vq: sample columns differ in length")
        points = np.column_stack(columns)
        points = points[np.all(np.isfinite(points), axis=1)]
        distinct = len(np.unique(points, axis=0))
        if distinct < self.n_states:
            raise ConfigError(
                f"discretiser.kmeans_vq: {distinct} distinct sample points for "
                f"n_states={self.n_states}; lower n_states or fit on more episodes"
            )
        self.mean = points.mean(axis=0)
        std = points.std(axis=0)
        self.std = np.where(std > 0, std, 1.0)
        scaled = (points - self.mean) / self.std
        from scipy.cluster.vq import kmeans2  # imported here: scipy.cluster costs ~0.4 s

        centroids, _ = kmeans2(
            scaled,
            self.n_states,
            iter=self.iterations,
            minit="++",
            seed=np.random.default_rng(self.seed),
        )
        self.centroids = np.ascontiguousarray(centroids, dtype=np.float64)

    def __call__(self, observation: np.ndarray) -> int:
        """The index of the centroid nearest to ``observation``'s clustered features."""
        if self.centroids is None:
            raise RuntimeError("kmeans_vq discretiser used before fit()")
        x = (np.asarray(observation, dtype=np.float64)[self.feature_index] - self.mean) / self.std
        return int(np.argmin(((self.centroids - x) ** 2).sum(axis=1)))

    def describe(self, state: int) -> dict[str, float]:
        """The centroid of ``state`` in the features' own units."""
        if self.centroids is None:
            raise RuntimeError("kmeans_vq discretiser used before fit()")
        centre = self.centroids[state] * self.std + self.mean
        return {name: float(value) for name, value in zip(self.features, centre, strict=True)}

    def spec(self) -> dict[str, Any]:
        """The fitted state as plain lists (written beside the Q-table)."""
        if self.centroids is None:
            raise RuntimeError("kmeans_vq discretiser has not been fitted")
        return {
            "features": list(self.features),
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "centroids": self.centroids.tolist(),
        }

    def load_spec(self, spec: Mapping[str, Any]) -> None:
        """Restore :meth:`spec` (from a checkpoint), so a resumed run maps states identically."""
        if list(spec["features"]) != list(self.features):
            raise ConfigError(
                f"discretiser.kmeans_vq: checkpoint was fitted on {list(spec['features'])}, "
                f"config says {list(self.features)}"
            )
        centroids = np.asarray(spec["centroids"], dtype=np.float64)
        if centroids.shape != (self.n_states, len(self.features)):
            raise ConfigError(
                f"discretiser.kmeans_vq: checkpoint has {centroids.shape[0]} centroids, "
                f"config says n_states={self.n_states}"
            )
        self.mean = np.asarray(spec["mean"], dtype=np.float64)
        self.std = np.asarray(spec["std"], dtype=np.float64)
        self.centroids = centroids


@register("discretiser", "kmeans_vq")
def kmeans_vq(
    features: Sequence[str],
    feature_names: Sequence[str],
    n_states: int = 64,
    seed: int = 0,
    iterations: int = 50,
    demonstrations: str | None = None,
    fit_episodes: int = 50,
) -> KMeansDiscretiser:
    """Nearest of k k-means centroids over named features, fitted like ``quantile``."""
    return KMeansDiscretiser(
        features=list(features),
        feature_names=feature_names,
        n_states=n_states,
        seed=seed,
        iterations=iterations,
        demonstrations=demonstrations,
        fit_episodes=fit_episodes,
    )
