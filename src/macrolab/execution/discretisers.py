"""State discretisers (registry ``discretiser``): a simulator observation -> a state index.

Tabular learners need a finite state set. A simulator exposes its observation as a flat Box of
*named* features (``env.feature_names``); a discretiser bins some of them by name and combines
the bins into one index in ``range(n_states)`` (row-major: the last feature varies fastest).

- ``grid``: bin edges from config, per feature either an explicit list of interior edges
  (``[-3, -1, 1, 3]`` makes 5 bins), a uniform spec ``{low, high, bins}`` (values outside
  ``low..high`` fall into the end bins), or track-relative edges ``{edges, scale}``: E-Track 5's
  edges scaled by the track's half width or its section's grip-limited corner speed relative
  to E-Track 5's (so exactly the written edges on E-Track 5).
- ``quantile``: the same grid, but a feature given as a bin count is binned at the quantiles of
  sample observations (equal-frequency bins), fitted before training on the demonstrator's
  own driving (``demonstrations: <demo file>``) or on rollouts of the random macro policy.

Both are grids, so both run on the compiled path: :meth:`GridDiscretiser.grid_arrays` hands the
edges to numba. A value ``v`` falls in bin ``#{edges <= v}`` in both paths.

Both take ``tilings: T`` (default 1). With T > 1 the observation is binned by T copies of the
grid, copy ``t`` shifted by ``(t / T - 1/2)`` of each feature's mean bin width (tile coding; a
feature with a single edge is not shifted), and the state is the code ``sum_t s_t n^t`` of the
T cells (``n`` cells per grid, ``n_states = n^T``). A learner over it keeps one table per grid
and averages them (:meth:`macrolab.execution.learners.TabularLearner.use_tilings`): nearby
observations share most cells, so what is learnt in one state carries over to its neighbours,
while T offset grids still tell apart what one grid of the same bins would alias.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from macrolab.errors import ConfigError
from macrolab.registry import register


def _check_features(
    kind: str, features: Mapping[str, Any], feature_names: Sequence[str]
) -> list[int]:
    if not features:
        raise ConfigError(f"discretiser.{kind}: 'features' is empty; name at least one feature")
    index = []
    for name in features:
        if name not in feature_names:
            raise ConfigError(
                f"discretiser.{kind}: feature {name!r} is not an observation feature of the "
                f"simulator; it has: {', '.join(feature_names)}"
            )
        index.append(list(feature_names).index(name))
    return index


#: What a track-relative spec ``{edges, scale}`` may scale by (see :func:`parse_edges`).
TRACK_SCALES: tuple[str, ...] = ("half_width", "corner_speed")


def parse_edges(
    kind: str,
    name: str,
    spec: Any,
    section_length_m: float | None = None,
    track_scales: Mapping[str, float] | None = None,
) -> np.ndarray:
    """Interior bin edges from a list, from ``{low, high, bins}`` (uniform), or from
    ``{edges, scale}`` (track-relative).

    In a uniform spec ``low`` / ``high`` may be ``section``: the simulator's section length
    (``section_length_m``), so progress bins follow whatever section the simulator drives.
    ``{edges: [...], scale: half_width | corner_speed}`` gives E-Track 5's edges, multiplied by
    how this track compares with E-Track 5 (``track_scales``, from
    :func:`macrolab.simulators.common.track_scales`: 1.0 on E-Track 5).
    """
    where = f"discretiser.{kind}.features.{name}"
    if isinstance(spec, Mapping) and "scale" in spec:
        if set(spec) != {"edges", "scale"}:
            raise ConfigError(
                f"{where}: a track-relative spec needs exactly edges, scale; got {dict(spec)}"
            )
        scale = spec["scale"]
        if scale not in TRACK_SCALES:
            raise ConfigError(
                f"{where}: scale must be one of {', '.join(TRACK_SCALES)}, got {scale!r}"
            )
        if not track_scales or scale not in track_scales:
            raise ConfigError(
                f"{where}: scale {scale!r} needs a simulator with a macrolab track "
                "(track_driving or pymunk); give plain edges for this one"
            )
        factor = float(track_scales[scale])
        edges = parse_edges(kind, name, list(spec["edges"]), section_length_m)
        return edges if factor == 1.0 else edges * factor
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"low", "high", "bins"}
        if unknown or not {"low", "high", "bins"} <= set(spec):
            raise ConfigError(
                f"{where}: a uniform spec needs exactly low, high, bins; got {dict(spec)}"
            )
        low, high = (_bound(where, spec[key], section_length_m) for key in ("low", "high"))
        bins = int(spec["bins"])
        if bins < 1 or not high > low:
            raise ConfigError(f"{where}: needs bins >= 1 and high > low, got {dict(spec)}")
        return np.linspace(low, high, bins + 1)[1:-1].astype(np.float64)
    if isinstance(spec, Sequence) and not isinstance(spec, str):
        edges = np.asarray([_bound(where, v, section_length_m) for v in spec], dtype=np.float64)
        if len(edges) and np.any(np.diff(edges) <= 0):
            raise ConfigError(f"{where}: bin edges must be strictly increasing, got {list(spec)}")
        return edges
    raise ConfigError(f"{where}: expected a list of bin edges or {{low, high, bins}}, got {spec!r}")


def _bound(where: str, value: Any, section_length_m: float | None) -> float:
    if value == "section":
        if section_length_m is None:
            raise ConfigError(
                f"{where}: 'section' needs a simulator with a section length (section_length_m)"
            )
        return float(section_length_m)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: expected a number or 'section', got {value!r}")
    return float(value)


class GridDiscretiser:
    """A product grid over named observation features.

    Attributes:
        feature_names: every feature of the simulator's observation, in order.
        features: the binned feature names, in index order.
        feature_index: int64[F], their columns in the observation.
        edges: one float64 array of interior edges per binned feature.
        tilings: how many offset copies of the grid bin each observation (1: a plain grid).
        n_tile_states: cells per grid, the product of the bin counts.
        n_states: ``n_tile_states ** tilings``, the number of state codes.
    """

    kind = "grid"

    def __init__(
        self, features: Mapping[str, np.ndarray], feature_names: Sequence[str], tilings: int = 1
    ) -> None:
        if isinstance(tilings, bool) or not isinstance(tilings, int) or tilings < 1:
            raise ConfigError(
                f"discretiser.{self.kind}.tilings must be an int >= 1, got {tilings!r}"
            )
        self.tilings = tilings
        self.feature_names = tuple(feature_names)
        self.feature_index = np.asarray(
            _check_features(self.kind, features, self.feature_names), dtype=np.int64
        )
        self.features = tuple(features)
        self.edges = [np.asarray(features[name], dtype=np.float64) for name in self.features]
        self._update_strides()

    def _update_strides(self) -> None:
        bins = np.array([len(e) + 1 for e in self.edges], dtype=np.int64)
        self.bins = bins
        self.strides = np.ones(len(bins), dtype=np.int64)
        for f in range(len(bins) - 2, -1, -1):
            self.strides[f] = self.strides[f + 1] * bins[f + 1]
        self.n_tile_states = int(np.prod(bins))
        if self.n_tile_states**self.tilings >= 2**62:
            raise ConfigError(
                f"discretiser.{self.kind}: {self.tilings} tilings of {self.n_tile_states} cells "
                "make more state codes than an int64 holds; use fewer tilings or bins"
            )
        self.n_states = self.n_tile_states**self.tilings
        self.tile_edges = [
            [edges + self._shift(t, edges) for edges in self.edges] for t in range(self.tilings)
        ]

    def _shift(self, t: int, edges: np.ndarray) -> float:
        if self.tilings == 1 or len(edges) < 2:
            return 0.0
        return (t / self.tilings - 0.5) * float(np.mean(np.diff(edges)))

    needs_fit = False

    def __call__(self, observation: np.ndarray) -> int:
        """The state index of one observation (the code of its T cells when tilings > 1)."""
        code = 0
        for t in range(self.tilings - 1, -1, -1):
            code = code * self.n_tile_states + self._cell(self.tile_edges[t], observation)
        return code

    def _cell(self, edges: Sequence[np.ndarray], observation: np.ndarray) -> int:
        cell = 0
        for f, column in enumerate(self.feature_index):
            cell += int(np.count_nonzero(edges[f] <= observation[column])) * int(self.strides[f])
        return cell

    def cells(self, state: int) -> list[int]:
        """The cell of each tiling in ``state`` (``[state]`` for a plain grid)."""
        n = self.n_tile_states
        return [(state // n**t) % n for t in range(self.tilings)]

    def bin_of(self, state: int) -> dict[str, int]:
        """The bin of each feature in ``state`` (in the first tiling's grid)."""
        state = state % self.n_tile_states
        return {
            name: int(state // self.strides[f]) % int(self.bins[f])
            for f, name in enumerate(self.features)
        }

    def describe(self, state: int) -> dict[str, tuple[float, float]]:
        """The value range ``[low, high)`` of each feature in ``state`` (inf at the ends; the
        first tiling's grid)."""
        out = {}
        for f, (name, b) in enumerate(self.bin_of(state).items()):
            edges = np.concatenate(([-np.inf], self.tile_edges[0][f], [np.inf]))
            out[name] = (float(edges[b]), float(edges[b + 1]))
        return out

    def grid_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(feature_index int64[F], edges float64[T, E], edge_offsets int64[F+1], strides
        int64[F]): row ``t`` of ``edges`` is tiling ``t``'s edges, features concatenated."""
        offsets = np.zeros(len(self.edges) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(e) for e in self.edges])
        flat = np.zeros((self.tilings, int(offsets[-1])), dtype=np.float64)
        for t, edges in enumerate(self.tile_edges):
            if edges:
                flat[t] = np.concatenate(edges)
        return self.feature_index, flat, offsets, self.strides

    def spec(self) -> dict[str, list[float]]:
        """The edges as plain lists (written beside the Q-table so states stay readable)."""
        return {name: self.edges[f].tolist() for f, name in enumerate(self.features)}


@register("discretiser", "grid")
def grid(
    features: Mapping[str, Any],
    feature_names: Sequence[str],
    section_length_m: float | None = None,
    tilings: int = 1,
    track_scales: Mapping[str, float] | None = None,
) -> GridDiscretiser:
    """Product grid over named observation features, bin edges from config."""
    return GridDiscretiser(
        {
            name: parse_edges("grid", name, spec, section_length_m, track_scales)
            for name, spec in features.items()
        },
        feature_names,
        tilings,
    )


class QuantileDiscretiser(GridDiscretiser):
    """A grid whose bins for some features are equal-frequency bins fitted on samples.

    Features given as an int are fitted (that many bins at the sample quantiles); features
    given as edges or ``{low, high, bins}`` stay fixed, e.g. uniform progress bins along the
    section with quantile bins of lateral offset and speed.
    """

    kind = "quantile"

    def __init__(
        self,
        features: Mapping[str, Any],
        feature_names: Sequence[str],
        demonstrations: str | None,
        fit_episodes: int,
        section_length_m: float | None = None,
        tilings: int = 1,
        track_scales: Mapping[str, float] | None = None,
    ) -> None:
        self.fitted_bins: dict[str, int] = {}
        fixed: dict[str, np.ndarray] = {}
        for name, spec in features.items():
            if isinstance(spec, int) and not isinstance(spec, bool):
                if spec < 1:
                    raise ConfigError(f"discretiser.quantile.features.{name}: bins must be >= 1")
                self.fitted_bins[name] = spec
                fixed[name] = np.zeros(0)
            else:
                fixed[name] = parse_edges("quantile", name, spec, section_length_m, track_scales)
        super().__init__(fixed, feature_names, tilings)
        self.demonstrations = demonstrations
        self.fit_episodes = int(fit_episodes)
        self.needs_fit = bool(self.fitted_bins)

    def fit(self, samples: Mapping[str, np.ndarray]) -> None:
        """Set the fitted features' edges at the quantiles of ``samples[name]``."""
        for f, name in enumerate(self.features):
            if name not in self.fitted_bins:
                continue
            values = np.asarray(samples[name], dtype=np.float64)
            values = values[np.isfinite(values)]
            if len(values) == 0:
                raise ConfigError(f"discretiser.quantile: no samples of feature {name!r} to fit on")
            n = self.fitted_bins[name]
            qs = np.quantile(values, np.arange(1, n) / n) if n > 1 else np.zeros(0)
            self.edges[f] = np.unique(qs).astype(np.float64)
        self.needs_fit = False
        self._update_strides()

    def load_spec(self, spec: Mapping[str, Sequence[float]]) -> None:
        """Restore fitted edges (from a checkpoint), so a resumed run bins identically."""
        for f, name in enumerate(self.features):
            self.edges[f] = np.asarray(spec[name], dtype=np.float64)
        self.needs_fit = False
        self._update_strides()


@register("discretiser", "quantile")
def quantile(
    features: Mapping[str, Any],
    feature_names: Sequence[str],
    demonstrations: str | None = None,
    fit_episodes: int = 50,
    section_length_m: float | None = None,
    tilings: int = 1,
    track_scales: Mapping[str, float] | None = None,
) -> QuantileDiscretiser:
    """Grid with equal-frequency bins fitted on the demonstrations (or random-macro rollouts)."""
    return QuantileDiscretiser(
        features,
        feature_names,
        demonstrations,
        fit_episodes,
        section_length_m,
        tilings,
        track_scales,
    )
