"""Maximin (Eq. 5-7) against brute force; k-medoids against the kmedoids package; random."""

from __future__ import annotations

import itertools

import kmedoids
import numpy as np
import pytest

from macrolab import registry
from macrolab.errors import ConfigError, MacrolabError
from macrolab.generation.candidates import Candidates, generate_candidates
from macrolab.generation.distances import Diff, Spans
from macrolab.generation.selectors import KMedoids, Maximin, RandomSelector, maximin_select
from macrolab.primitives import Primitives

from .conftest import random_primitives

DIFF = Diff()


def full_matrix(primitives, candidates):
    spans = Spans.from_candidates(primitives, candidates)
    n = len(spans)
    return np.array(
        [[DIFF.pair(*spans.span(i), *spans.span(j)) for j in range(n)] for i in range(n)]
    )


def brute_force_maximin(matrix: np.ndarray, k: int) -> list[int]:
    """Eq. 5-7 literally on a full matrix: b1 = c1, b2 = argmax d(b1, .), then max-min."""
    n = len(matrix)
    chosen = [0]
    while len(chosen) < k:
        best, best_score = None, -1.0
        for h in range(n):
            if h in chosen:
                continue
            score = min(matrix[b, h] for b in chosen)
            if score > best_score:  # strict: ties keep the lowest index
                best, best_score = h, score
        chosen.append(best)
    return chosen


def radius(matrix: np.ndarray, centres) -> float:
    return float(matrix[list(centres)].min(axis=0).max())


@pytest.mark.parametrize("seed", range(8))
def test_maximin_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    primitives = random_primitives(rng, int(rng.integers(8, 40)), n_races=2, max_ticks=15)
    candidates = generate_candidates(primitives, 400)
    matrix = full_matrix(primitives, candidates)
    k = min(len(candidates), int(rng.integers(2, 12)))
    got = Maximin().select(primitives, candidates, DIFF, k, rng)
    assert got.tolist() == brute_force_maximin(matrix, k)
    assert got[0] == 0


@pytest.mark.parametrize("seed", range(6))
def test_maximin_is_a_2_approximation_of_the_k_center_radius(seed):
    rng = np.random.default_rng(100 + seed)
    primitives = random_primitives(rng, 10, max_ticks=12)
    candidates = generate_candidates(primitives, 300)
    candidates = candidates.subset(np.arange(min(len(candidates), 16)))
    matrix = full_matrix(primitives, candidates)
    for k in (2, 3, 4):
        got = maximin_select(Spans.from_candidates(primitives, candidates), DIFF, k)
        optimum = min(
            radius(matrix, centres) for centres in itertools.combinations(range(len(matrix)), k)
        )
        assert radius(matrix, got) <= 2 * optimum + 1e-9


class UnprunedDiff(Diff):
    """Diff without its pruned Maximin step: the plain running minimum, the reference."""

    maximin_step = None


@pytest.mark.parametrize("seed", range(4))
def test_maximin_pruned_by_the_triangle_inequality_equals_the_plain_minimum(seed):
    from macrolab.generation.synthetic import synthetic_driving_primitives

    primitives = synthetic_driving_primitives(n_races=2, seed=seed)  # quantised: many duplicates
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 1500))
    k = 60
    pruned = maximin_select(spans, DIFF, k)
    assert pruned.tolist() == maximin_select(spans, UnprunedDiff(), k).tolist()
    rng = np.random.default_rng(seed)
    primitives = random_primitives(rng, 300, n_races=3, max_ticks=20)
    spans = Spans.from_candidates(primitives, generate_candidates(primitives, 600))
    expected = maximin_select(spans, UnprunedDiff(), k).tolist()
    assert maximin_select(spans, DIFF, k).tolist() == expected


def test_ties_go_to_the_lowest_index_and_duplicates_come_last():
    # Candidates: 0 = zero, 1 and 2 equidistant from 0, 3 = a duplicate of 0.
    movements = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]], np.float32)
    primitives = Primitives.from_arrays(movements, [100] * 4, [0, 1, 2, 3])
    candidates = Candidates(np.arange(4, dtype=np.int64), np.arange(1, 5, dtype=np.int64))
    chosen = maximin_select(Spans.from_candidates(primitives, candidates), DIFF, 4)
    assert chosen.tolist() == [0, 1, 2, 3]  # 1 before 2 (tie); duplicate 3 only at the end


def test_duplicates_of_chosen_are_never_taken_while_others_remain(rng):
    # Many exact repeats of two patterns, one distinct straggler.
    pattern = np.array([[0.5, 0.5, 0], [-0.5, 0, 0.5]], np.float32)
    movements = np.concatenate([np.tile(pattern, (10, 1)), [[0.1, 0.1, 0.1]]])
    primitives = Primitives.from_arrays(movements, [100] * 21, np.arange(21))
    candidates = generate_candidates(primitives, 100)  # single primitives only
    chosen = maximin_select(Spans.from_candidates(primitives, candidates), DIFF, 5)
    assert sorted(chosen[:3].tolist()) == [0, 1, 20]
    assert len(set(chosen.tolist())) == 5


def test_maximin_refuses_k_beyond_candidates(rng):
    primitives = random_primitives(rng, 3, max_ticks=1)
    candidates = generate_candidates(primitives, 20)
    with pytest.raises(MacrolabError, match="only 3 candidates"):
        Maximin().select(primitives, candidates, DIFF, 4, rng)
    with pytest.raises(ConfigError, match="k must be"):
        Maximin().select(primitives, candidates, DIFF, 0, rng)


def test_kmedoids_matches_fasterpam_on_our_matrix(rng):
    primitives = random_primitives(rng, 60, n_races=2, max_ticks=20)
    candidates = generate_candidates(primitives, 500)
    selector = KMedoids(progress=False)
    got = selector.select(primitives, candidates, DIFF, 6, np.random.default_rng(5))
    # The same seed draw, the kmedoids package on a matrix we build the slow way.
    seed = int(np.random.default_rng(5).integers(0, 2**31 - 1))
    reference = kmedoids.fasterpam(
        full_matrix(primitives, candidates).astype(np.float32), 6, init="random", random_state=seed
    )
    assert sorted(got.tolist()) == sorted(np.asarray(reference.medoids).tolist())
    assert len(set(got.tolist())) == 6
    assert selector.last_info["loss"] == pytest.approx(float(reference.loss), rel=1e-5)


def test_kmedoids_refuses_beyond_its_memory_bound_or_samples(rng):
    primitives = random_primitives(rng, 200, max_ticks=10)
    candidates = generate_candidates(primitives, 400)
    tiny = 40 * 40 * 4 / 1024**3  # room for a 40 x 40 float32 matrix
    with pytest.raises(MacrolabError, match="fits up to N=40"):
        KMedoids(max_memory_gib=tiny, progress=False).select(primitives, candidates, DIFF, 3, rng)
    sampler = KMedoids(max_memory_gib=tiny, sample=True, progress=False)
    got = sampler.select(primitives, candidates, DIFF, 3, np.random.default_rng(1))
    assert sampler.last_info["n"] == 40 and sampler.last_info["sampled"]
    again = KMedoids(max_memory_gib=tiny, sample=True, progress=False).select(
        primitives, candidates, DIFF, 3, np.random.default_rng(1)
    )
    assert got.tolist() == again.tolist()


def test_random_is_reproducible_and_distinct(rng):
    primitives = random_primitives(rng, 50)
    candidates = generate_candidates(primitives, 300)
    a = RandomSelector().select(primitives, candidates, DIFF, 10, np.random.default_rng(3))
    b = RandomSelector().select(primitives, candidates, DIFF, 10, np.random.default_rng(3))
    assert a.tolist() == b.tolist() and len(set(a.tolist())) == 10


def test_selectors_are_registered_and_validate_their_config():
    assert {"maximin", "kmedoids", "random"} <= set(registry.registry("selector").names())
    with pytest.raises(ConfigError, match="unknown key 'max_iters'"):
        registry.build("selector", {"name": "kmedoids", "max_iters": 3})
    with pytest.raises(ConfigError, match="init"):
        registry.build("selector", {"name": "kmedoids", "init": "kmeans++"})


def test_kmedoids_bound_never_exceeds_the_machines_memory(rng, monkeypatch):
    import macrolab.generation.selectors as selectors

    monkeypatch.setattr(selectors, "physical_memory_gib", lambda: 40 * 40 * 4 / 0.9 / 1024**3)
    primitives = random_primitives(rng, 200, max_ticks=10)
    candidates = generate_candidates(primitives, 400)
    with pytest.raises(MacrolabError, match="90% of this machine's"):
        KMedoids(progress=False).select(primitives, candidates, DIFF, 3, rng)


def test_clara_is_close_to_fasterpam_and_reproducible(rng):
    """CLARA (samples of 150 of over 800 candidates) against FasterPAM on the full matrix: K
    distinct medoids, the same for the same seed, and a loss within 10% of FasterPAM's."""
    from macrolab.generation.selectors import medoid_loss

    primitives = random_primitives(rng, 400, n_races=2, max_ticks=10)
    candidates = generate_candidates(primitives, 500)
    spans = Spans.from_candidates(primitives, candidates)
    assert len(candidates) > 800

    def clara(seed):
        return KMedoids(method="clara", clara_sample=150, clara_draws=4, progress=False).select(
            primitives, candidates, DIFF, 8, np.random.default_rng(seed)
        )

    got = clara(2)
    assert len(set(got.tolist())) == 8 and got.tolist() == clara(2).tolist()
    exact = KMedoids(progress=False).select(
        primitives, candidates, DIFF, 8, np.random.default_rng(2)
    )
    assert medoid_loss(spans, DIFF, got) <= 1.10 * medoid_loss(spans, DIFF, exact)
    # auto: exact up to exact_max_n, CLARA above
    auto = KMedoids(exact_max_n=100, clara_sample=150, clara_draws=4, progress=False)
    assert auto.select(primitives, candidates, DIFF, 8, np.random.default_rng(2)).tolist() == (
        got.tolist()
    )
    assert auto.last_info["method"] == "clara" and auto.last_info["sample"] == 150
    with pytest.raises(ConfigError, match="selector.method"):
        registry.build("selector", {"name": "kmedoids", "method": "fast"})


def test_kmedoids_does_not_import_scikit_learn():
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from macrolab.generation.selectors import _import_kmedoids\n"
        "km = _import_kmedoids(); m = np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], np.float32)\n"
        "print(sorted(km.fasterpam(m, 1, random_state=0).medoids.tolist()), 'sklearn' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["[1]", "False"]
