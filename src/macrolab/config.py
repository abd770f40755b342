"""Checks on composed configs, run before any work so a user mistake costs nothing.

Hydra composes; these helpers validate. Each raises :class:`~macrolab.errors.ConfigError` with
one line naming the key (in dotted form, as a user would override it) and what was expected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError, MissingMandatoryValue

from macrolab.errors import ConfigError


def to_container(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """Resolve a config into plain containers; a missing value or a bad interpolation is one line."""
    if not isinstance(cfg, DictConfig):
        return dict(cfg)
    try:
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    except MissingMandatoryValue as error:
        key = getattr(error, "full_key", None) or str(error)
        raise ConfigError(
            f"missing required value {key!r} (set it on the command line: {key}=...)"
        ) from None
    except InterpolationResolutionError as error:
        key = getattr(error, "full_key", None) or "?"
        reason = " ".join(str(error).splitlines()[0].split())
        raise ConfigError(f"{key}: cannot resolve its interpolation: {reason}") from None


def require_keys(cfg: Mapping[str, Any], allowed: Iterable[str], *, where: str = "") -> None:
    """Reject keys outside ``allowed`` (a misspelt key in a user's YAML is not silently ignored)."""
    allowed = set(allowed)
    prefix = f"{where}." if where else ""
    for key in cfg:
        if key not in allowed:
            raise ConfigError(
                f"unknown key {prefix}{key!r}; expected one of: {', '.join(sorted(allowed))}"
            )


def positive_int(cfg: Mapping[str, Any], key: str, *, where: str = "") -> int:
    """The value at ``key`` as an int > 0."""
    value = _get(cfg, key, where)
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(f"{_name(where, key)} must be a whole number > 0, got {value!r}")
    return value


def non_negative_number(cfg: Mapping[str, Any], key: str, *, where: str = "") -> float:
    """The value at ``key`` as a float >= 0."""
    value = _get(cfg, key, where)
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise ConfigError(f"{_name(where, key)} must be a number >= 0, got {value!r}")
    return float(value)


def positive_number(cfg: Mapping[str, Any], key: str, *, where: str = "") -> float:
    """The value at ``key`` as a float > 0."""
    value = _get(cfg, key, where)
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ConfigError(f"{_name(where, key)} must be a number > 0, got {value!r}")
    return float(value)


def _get(cfg: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in cfg:
        raise ConfigError(f"missing required key {_name(where, key)!r}")
    return cfg[key]


def _name(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key
