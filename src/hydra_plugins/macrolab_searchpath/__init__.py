"""Hydra search-path plugin: the config packages of installed macrolab plugins.

A macrolab plugin ships its config files as a Python package (a folder with an ``__init__.py``
holding ``distance/<name>.yaml``, ``selector/<name>.yaml``, ...) and names it in the
entry-point group ``macrolab.configs``::

    [project.entry-points."macrolab.configs"]
    tslib = "macrolab_tslib.conf"

Hydra imports every module under the ``hydra_plugins`` namespace package at start-up and asks
each :class:`~hydra.plugins.search_path_plugin.SearchPathPlugin` to extend the config search
path. This one appends ``pkg://<package>`` for every such entry point, after macrolab's own
``pkg://macrolab.conf``, so after ``pip install their-plugin`` a user writes
``distance=their_name`` and nothing else. Built-in config files come first: a plugin cannot
shadow ``distance=diff``.

Only macrolab's apps are touched (the search path must already hold ``pkg://macrolab.conf``),
so other Hydra programs in the same environment see no change. A config package that cannot be
imported, or has no ``__init__.py``, is skipped with a warning naming the plugin and its entry
point; every other config keeps working.

When the search path is macrolab's, the plugin also fills Hydra's ConfigStore with the schemas
that macrolab's config files name first in their defaults lists
(:func:`macrolab.apps.schemas.store_schemas`: every registered component's, plugins' included).

This module must stay cheap and free of side effects at import time: Hydra imports it in every
Hydra program of the environment.
"""

from __future__ import annotations

import importlib.util
import os
import warnings
from importlib.metadata import EntryPoint, entry_points
from typing import NamedTuple

from hydra.core.config_search_path import ConfigSearchPath, SearchPathQuery
from hydra.plugins.search_path_plugin import SearchPathPlugin

#: Entry-point group naming each plugin's config package (a dotted module path).
CONFIG_ENTRY_POINT_GROUP = "macrolab.configs"
#: macrolab's own config package, the anchor after which plugin configs are appended.
MACROLAB_CONFIG_PATH = "pkg://macrolab.conf"
#: A ``--config-dir`` for macrolab's command-line check (``macrolab.apps.hydra_app``), which
#: composes through Hydra's public API: the folder goes where Hydra puts ``--config-dir``.
CONFIG_DIR_ENV = "MACROLAB_CHECK_CONFIG_DIR"


class PluginConfigPath(NamedTuple):
    """One plugin config package found through :data:`CONFIG_ENTRY_POINT_GROUP`.

    (A NamedTuple, not a dataclass: Hydra executes this module before it is in
    ``sys.modules``, which dataclasses need.)
    """

    distribution: str
    entry_point: str
    package: str

    @property
    def search_path(self) -> str:
        """The package as a Hydra search-path element."""
        return f"pkg://{self.package}"

    @property
    def provider(self) -> str:
        """The provider name Hydra shows for this path (``--info searchpath``)."""
        return f"macrolab-plugin:{self.distribution}"


def plugin_config_paths(*, warn: bool = True) -> list[PluginConfigPath]:
    """Every usable plugin config package, in entry-point order (sorted by distribution).

    A package that cannot be imported or is not a regular package (no ``__init__.py``, which
    Hydra's ``pkg://`` source requires) is left out, with a warning if ``warn``.
    """
    found: list[PluginConfigPath] = []
    points = sorted(
        entry_points(group=CONFIG_ENTRY_POINT_GROUP),
        key=lambda ep: (_distribution(ep), ep.name),
    )
    for entry_point in points:
        path = PluginConfigPath(
            distribution=_distribution(entry_point),
            entry_point=f"{entry_point.name} = {entry_point.value}",
            package=_package_name(entry_point.value),
        )
        problem = _problem_with(path.package)
        if problem is None:
            found.append(path)
        elif warn:
            # The category is macrolab's PluginWarning when macrolab is importable; the plain
            # UserWarning keeps this module importable on its own.
            warnings.warn(
                f"plugin {path.distribution!r} (entry point {path.entry_point!r} in group "
                f"{CONFIG_ENTRY_POINT_GROUP!r}): its configs are skipped: {problem}",
                _warning_category(),
                stacklevel=2,
            )
    return found


class MacrolabSearchPathPlugin(SearchPathPlugin):
    """Append every installed macrolab plugin's config package to macrolab apps' search path,
    and store the config schemas those apps compose from."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        """Add plugin config packages, only when composing macrolab's own configs."""
        present = {element.path for element in search_path.get_path()}
        if MACROLAB_CONFIG_PATH not in present:
            return
        from macrolab.apps.schemas import store_schemas

        store_schemas()  # the schema/... nodes macrolab's config files start from
        config_dir = os.environ.get(CONFIG_DIR_ENV)
        if config_dir and f"file://{config_dir}" not in present:
            search_path.prepend(
                provider="command-line",
                path=f"file://{config_dir}",
                anchor=SearchPathQuery(provider="schema"),
            )
        for path in plugin_config_paths():
            if path.search_path not in present:
                search_path.append(provider=path.provider, path=path.search_path)
                present.add(path.search_path)


def _distribution(entry_point: EntryPoint) -> str:
    dist = entry_point.dist
    return dist.name if dist is not None else entry_point.name


def _package_name(value: str) -> str:
    """The dotted package of an entry-point value (``pkg://`` and ``:attr`` forms tolerated)."""
    value = value.strip()
    value = value.removeprefix("pkg://")
    return value.split(":", 1)[0].strip().replace("/", ".").rstrip(".")


def _problem_with(package: str) -> str | None:
    """Why ``package`` cannot serve Hydra configs, or None if it can."""
    try:
        spec = importlib.util.find_spec(package)
    except Exception as error:  # the parent package failed to import: report, do not crash
        return f"importing {package!r} failed: {type(error).__name__}: {error}"
    if spec is None:
        return f"no module named {package!r}"
    if spec.submodule_search_locations is None:
        return f"{package!r} is a module, expected a package folder holding <group>/<name>.yaml"
    if spec.origin is None or not spec.origin.endswith("__init__.py"):
        return f"{package!r} has no __init__.py (Hydra's pkg:// config source needs one)"
    return None


def _warning_category() -> type[Warning]:
    try:
        from macrolab.registry import PluginWarning
    except Exception:
        return UserWarning
    return PluginWarning
