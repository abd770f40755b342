"""Fig. 5: per-arm mean and 95% band over seeds, on an axis that shows where the arms differ;
an arm that never finished says so."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


def curves(base, seeds=5, episodes=2000, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for s in range(seeds):
        e = np.arange(episodes)
        c = base + 40 * np.exp(-e / 150) + rng.normal(0, 0.5, episodes) + 0.1 * s
        c[rng.random(episodes) > 0.7] = np.nan
        out.append(c)
    return out


def test_the_band_is_students_t_interval_of_the_seed_means():
    from scipy import stats

    from macrolab.experiment.figures import mean_band, running_mean

    per_seed = curves(15.0, seeds=4)
    mean, low, high, n = mean_band(per_seed, window=50)
    smoothed = np.array([running_mean(c, 50) for c in per_seed])
    e = 1500
    sample = smoothed[:, e]
    assert mean[e] == pytest.approx(sample.mean()) and n[e] == 4
    half = stats.t.ppf(0.975, 3) * sample.std(ddof=1) / 2
    assert (low[e], high[e]) == pytest.approx((sample.mean() - half, sample.mean() + half))
    one = mean_band(per_seed[:1], window=50)
    assert np.isnan(one[1]).all() and np.isnan(one[2]).all()  # no band from one seed


@settings(max_examples=25, deadline=None)
@given(st.lists(st.lists(st.one_of(st.floats(10, 60), st.just(np.nan)), min_size=1,
                         max_size=30), min_size=1, max_size=4))  # fmt: skip
def test_the_mean_lies_in_its_band_and_within_the_seeds(raw):
    from macrolab.experiment.figures import mean_band

    per_seed = [np.array(c, float) for c in raw]
    mean, low, high, n = mean_band(per_seed, window=5)
    finite = np.isfinite(low)
    assert (low[finite] <= mean[finite] + 1e-9).all() and (
        mean[finite] <= high[finite] + 1e-9
    ).all()
    assert (np.isfinite(mean) == (n > 0)).all()
    values = np.concatenate(per_seed)
    if np.isfinite(values).any():
        shown = mean[np.isfinite(mean)]
        assert (shown >= np.nanmin(values) - 1e-9).all() and (
            shown <= np.nanmax(values) + 1e-9
        ).all()


def test_the_axis_spans_the_difference_not_the_first_episodes():
    from macrolab.experiment.figures import section_time_figure

    figure = section_time_figure({"human": curves(17.0), "pbd": curves(15.6, seed=1)},
                                 demonstrator_s=15.0)  # fmt: skip
    axis = figure.axes[0]
    low, high = axis.get_ylim()
    assert 13.5 < low < 15.0 and 17.0 < high < 22.0  # not 15..60
    assert len(axis.collections) >= 2  # one band per arm
    labels = [t.get_text() for t in axis.get_legend().get_texts()]
    assert any("above the axis" in label for label in labels)


def test_an_arm_that_never_finished_says_so_on_the_figure():
    from macrolab.experiment.figures import section_time_figure

    figure = section_time_figure({"pbd": [np.full(300, np.nan)]}, demonstrator_s=15.0)
    words = " ".join(t.get_text() for t in figure.axes[0].texts)
    assert "pbd: no training episode finished the section (300 episodes x 1 seed)" in words
    assert figure.axes[0].get_xlim()[1] >= 300
    figure = section_time_figure({"human": [np.full(10, np.nan)], "pbd": curves(15.6)})
    labels = [t.get_text() for t in figure.axes[0].get_legend().get_texts()]
    assert "human: none finished" in labels
