"""Shared fixtures: small real inputs, never mocks of the thing under test."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def scratch_registry():
    """The registry, with whatever the test registers dropped afterwards (later tests, such as
    the conformance checks over every component, see only the real parts)."""
    from macrolab import registry

    registry.load_plugins()  # built-ins and plugins first, so the snapshot holds every real part
    saved = {kind: dict(registry.registry(kind)._components) for kind in registry.KINDS}
    yield registry
    for kind, components in saved.items():
        registry.registry(kind)._components.clear()
        registry.registry(kind)._components.update(components)
