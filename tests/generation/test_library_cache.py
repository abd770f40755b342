"""cached_library: one selection per distinct input, shared by every job (every seed of a
Maximin arm), each job's library equal to what generate_library gives it."""

from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from macrolab.generation.stage import (
    LIBRARY_CACHE,
    cached_library,
    generate_library,
    library_key,
)
from macrolab.generation.synthetic import synthetic_driving_primitives

DIFF = {"name": "diff"}
MAXIMIN = {"name": "maximin", "progress": False}
ARGS = {"k": 12, "eps_duration_ms": 1500, "distance": DIFF, "selector": MAXIMIN}


@pytest.fixture(scope="module")
def primitives():
    return synthetic_driving_primitives(n_races=1, seed=4)


def entries(cache_dir):
    return sorted((cache_dir / LIBRARY_CACHE).glob("*.json"))


def same_library(a, b):
    assert a.library.metadata == b.library.metadata
    assert a.indices.tolist() == b.indices.tolist()
    for x, y in zip(a.library.macros, b.library.macros, strict=True):
        np.testing.assert_array_equal(x.movements, y.movements)
        np.testing.assert_array_equal(x.duration_ms, y.duration_ms)
        assert x.provenance == y.provenance


def test_every_seed_of_maximin_shares_one_entry_and_gets_its_own_metadata(primitives, tmp_path):
    first = cached_library(primitives, tmp_path, seed=0, source="a.csv", **ARGS)
    assert not first.cached and len(entries(tmp_path)) == 1
    stored = entries(tmp_path)[0].read_bytes()
    for seed in (1, 2, 3):
        again = cached_library(primitives, tmp_path, seed=seed, source="a.csv", **ARGS)
        assert again.cached and again.seconds["select"] == 0.0
        same_library(again, generate_library(primitives, seed=seed, source="a.csv", **ARGS))
    assert len(entries(tmp_path)) == 1
    assert entries(tmp_path)[0].read_bytes() == stored  # read, never rewritten


def test_another_input_is_another_entry(primitives, tmp_path):
    cached_library(primitives, tmp_path, **ARGS)
    cached_library(primitives, tmp_path, **{**ARGS, "k": 13})
    cached_library(primitives, tmp_path, **{**ARGS, "eps_duration_ms": 1000})
    cached_library(primitives, tmp_path, movement_scale="device", **ARGS)
    other = synthetic_driving_primitives(n_races=1, seed=5)
    cached_library(other, tmp_path, **ARGS)
    assert len(entries(tmp_path)) == 5


def test_a_selector_that_draws_from_the_seed_keys_by_it(primitives):
    random = {**ARGS, "selector": {"name": "random"}}
    assert library_key(primitives, seed=0, **random) != library_key(primitives, seed=1, **random)
    assert library_key(primitives, seed=0, **ARGS) == library_key(primitives, seed=1, **ARGS)
    quiet = {**ARGS, "selector": {"name": "maximin", "progress": True}}
    assert library_key(primitives, **quiet) == library_key(primitives, **ARGS)


def test_random_selections_are_cached_per_seed(primitives, tmp_path):
    random = {**ARGS, "selector": {"name": "random"}}
    a = cached_library(primitives, tmp_path, seed=0, **random)
    b = cached_library(primitives, tmp_path, seed=1, **random)
    again = cached_library(primitives, tmp_path, seed=0, **random)
    assert again.cached and again.indices.tolist() == a.indices.tolist()
    assert a.indices.tolist() != b.indices.tolist() and len(entries(tmp_path)) == 2
    same_library(again, generate_library(primitives, seed=0, **random))


def test_an_entry_that_does_not_fit_is_selected_again(primitives, tmp_path):
    cached_library(primitives, tmp_path, **ARGS)
    (path,) = entries(tmp_path)
    entry = json.loads(path.read_text())
    path.write_text(json.dumps({**entry, "indices": [0, 0, 1]}))  # damaged by hand
    result = cached_library(primitives, tmp_path, **ARGS)
    assert not result.cached
    same_library(result, generate_library(primitives, **ARGS))
    assert json.loads(path.read_text())["indices"] == result.indices.tolist()


def test_parallel_jobs_select_once(primitives, tmp_path):
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(3, mp_context=context) as pool:
        jobs = [
            pool.submit(cached_library, primitives, tmp_path, seed=seed, **ARGS)
            for seed in range(3)
        ]
        results = [job.result(timeout=600) for job in jobs]
    assert sum(not result.cached for result in results) == 1  # one selected, the others read
    assert len({tuple(result.indices.tolist()) for result in results}) == 1
    assert len(entries(tmp_path)) == 1
