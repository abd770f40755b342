"""The config checks shared by every app."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from macrolab.config import non_negative_number, positive_int, require_keys, to_container
from macrolab.errors import ConfigError


def test_missing_value_names_the_key() -> None:
    with pytest.raises(ConfigError, match="missing required value 'input'"):
        to_container(OmegaConf.create({"input": "???"}))


def test_unresolvable_interpolation_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"^k: cannot resolve its interpolation"):
        to_container(OmegaConf.create({"k": "${oops}"}))


def test_range_checks_name_the_key() -> None:
    assert positive_int({"k": 3}, "k") == 3
    for bad in (0, -1, 1.5, True, "3"):
        with pytest.raises(ConfigError, match="k must be a whole number > 0"):
            positive_int({"k": bad}, "k")
    with pytest.raises(ConfigError, match="generation.eps_duration_ms must be a number >= 0"):
        non_negative_number({"eps_duration_ms": -5}, "eps_duration_ms", where="generation")
    with pytest.raises(ConfigError, match="unknown key 'kk'; expected one of: k, seed"):
        require_keys({"kk": 1}, ["k", "seed"])
