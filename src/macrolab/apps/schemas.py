"""The apps' structured-config schemas, stored in Hydra's ConfigStore before any composition.

Every config node has one: a component's is made from its signature when it registers
(:func:`macrolab.registry.schema_of`, ``schema/<kind>/<name>``), the shared settings' here
(``schema/settings/<group>``) and each app's own top-level keys (``schema/app/<config name>``)
are the dataclasses in :mod:`macrolab.config`, where every layer can read them. A config file names its schema first in its defaults list and
holds only the values it changes, so a misspelt key or a value of the wrong type fails in
Hydra's own composition, and every default has one source: the signature or the dataclass.
:func:`store_schemas` (called by ``macrolab.conf`` when Hydra imports it) fills the store.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from macrolab.config import APP_SCHEMAS, PathsSchema, TrackingSchema

#: Where the app and settings schemas go in the ConfigStore (with ``schema/<kind>/<name>``).
APP_GROUP = "schema/app"
SETTINGS_GROUP = "schema/settings"


_stored = False
_help_only = False
_stored_kinds: set[str] = set()  # the component kinds stored so far, when not all (_stored)
_kinds: tuple[str, ...] | None = None  # the kinds this process composes; None = every kind


def help_only() -> None:
    """This process only prints help: :func:`store_schemas` may take the schemas from the cache
    the last full run wrote (their defaults, untyped), not importing every component (about
    1-3 s of numba, gymnasium and simulators) to list the config."""
    global _help_only
    _help_only = True


@contextlib.contextmanager
def only_kinds(kinds: Sequence[str] | None) -> Iterator[None]:
    """Inside the block, :func:`store_schemas` stores the schemas of ``kinds``' components
    only (their built-ins and every plugin's), for an app that composes no other kind
    (``macrolab-generate``: distance and selector; the others' built-ins cost about 0.5 s).
    None: every kind, as outside the block."""
    global _kinds
    previous, _kinds = _kinds, None if kinds is None else tuple(kinds)
    try:
        yield
    finally:
        _kinds = previous


def store_schemas() -> None:
    """Fill Hydra's ConfigStore: every component's schema (by loading the registries, plugins
    included), the training settings' (from ``TrainingSettings``), the shared settings' and the
    apps'; inside :func:`only_kinds`, only those kinds' components. Idempotent; Hydra composes
    from it through its ``structured://`` source."""
    global _stored
    if _stored or (_kinds is not None and _stored_kinds.issuperset(_kinds)):
        return
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for name, schema in APP_SCHEMAS.items():
        store.store(group=APP_GROUP, name=name, node=schema)
    store.store(group=SETTINGS_GROUP, name="tracking", node=TrackingSchema)
    store.store(group=SETTINGS_GROUP, name="paths", node=PathsSchema)
    if _help_only and _store_cached(store):
        _stored = True
        return
    from macrolab import registry

    if _kinds is not None and not _help_only:  # --help without a cache: all, and the cache
        known = _plugin_kinds()  # None: not known yet, so every plugin is loaded
        registry.know_plugin_kinds(known)
        registry.load_kinds(_kinds)
        if known is None:
            _write_plugin_kinds()
        _stored_kinds.update(_kinds)
        return
    from macrolab.execution.training import TrainingSettings

    registry.load_plugins()  # each registration stores its component's schema
    training = registry.schema_of(TrainingSettings, title="Training", home=__name__)
    store.store(group=SETTINGS_GROUP, name="training", node=training)
    _stored = True
    _write_cache(store)
    _write_plugin_kinds()


def __getattr__(name: str) -> Any:
    """``TrainingSchema``, made by :func:`store_schemas` (a worker unpickling a config asks for
    it before anything is stored in it)."""
    if name == "TrainingSchema":
        store_schemas()
        if name in globals():
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# -- the cache --help reads -------------------------------------------------------------------

CACHE_ENV = "MACROLAB_SCHEMA_CACHE"  # a file path; default under $XDG_CACHE_HOME/macrolab


def cache_path() -> Path:
    """Where the schemas' defaults are cached for ``--help`` (``MACROLAB_SCHEMA_CACHE``)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "macrolab" / f"schemas-py{sys.version_info[0]}{sys.version_info[1]}.json"


def _sources() -> dict[str, Any]:
    """What the schemas are made from: each module's file (path, mtime, size), and the plugin
    entry points. The cache holds while these are unchanged."""
    from importlib.metadata import entry_points

    from macrolab import registry

    points = sorted(
        f"{ep.dist.name if ep.dist else ''} {ep.dist.version if ep.dist else ''} {ep.value}"
        for ep in entry_points(group=registry.ENTRY_POINT_GROUP)
    )
    return {"entry_points": points}


def _file_stamps(paths: list[str]) -> list[list[Any]]:
    stamps = []
    for path in paths:
        try:
            stat = os.stat(path)
        except OSError:
            return []
        stamps.append([path, stat.st_mtime_ns, stat.st_size])
    return stamps


def _schema_nodes(store: Any) -> dict[str, Any]:
    """Every ``schema/<kind>/<name>`` node of a component and the training settings, as plain
    defaults (the ConfigStore's repository is a tree of dicts, leaves ConfigNodes)."""
    nodes: dict[str, Any] = {}
    tree = store.repo.get("schema", {})
    for group, entries in tree.items():
        if f"schema/{group}" == APP_GROUP or not isinstance(entries, dict):
            continue
        for file, node in entries.items():
            if hasattr(node, "node"):
                key = f"schema/{group}/{file.removesuffix('.yaml')}"
                nodes[key] = OmegaConf.to_container(node.node, resolve=False)
    return nodes


def _write_cache(store: Any) -> None:
    """Write the defaults of every schema (best effort: a read-only home just has no cache)."""
    modules = {sys.modules[c.factory.__module__] for c in _components()}
    files = sorted(
        {str(getattr(m, "__file__", "")) for m in modules if getattr(m, "__file__", None)}
        | {__file__, sys.modules["macrolab.execution.training"].__file__ or ""}
    )
    content = {"sources": _sources(), "files": _file_stamps(files), "nodes": _schema_nodes(store)}
    _write_best_effort(cache_path(), json.dumps(content, default=str))


def _store_cached(store: Any) -> bool:
    """Store the cached defaults if the cache is fresh; False if there is none or it is stale."""
    try:
        content = json.loads(cache_path().read_text(encoding="utf-8"))
        files = [entry[0] for entry in content["files"]]
        fresh = (
            bool(files)
            and _file_stamps(files) == content["files"]
            and content["sources"] == _sources()
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return False
    if not fresh:
        return False
    for key, node in content["nodes"].items():
        group, _, name = key.rpartition("/")
        store.store(group=group, name=name, node=node)
    return True


# -- which kinds each plugin registers, so an app of a few kinds imports only their plugins ---


def _plugin_kinds_path() -> Path:
    path = cache_path()
    return path.with_name(f"plugin-kinds-{path.name.rpartition('-')[2]}")


def _write_plugin_kinds() -> None:
    """Record the kinds each loaded plugin entry point registered (best effort), keyed like
    the schema cache by the entry points and the plugin modules' files. Entry points that
    registered nothing (or failed) are not recorded: they are always imported (and warn)."""
    from macrolab import registry

    plugin = [c for c in registry.loaded_components() if c.provider != registry.BUILTIN_PROVIDER]
    if not registry.plugins_loaded() or any(c.entry_point is None for c in plugin):
        return  # not every plugin seen, or a component no entry point accounts for
    kinds: dict[str, set[str]] = {}
    for component in plugin:
        kinds.setdefault(str(component.entry_point), set()).add(component.kind)
    modules = {c.factory.__module__ for c in plugin}
    modules |= {label.split(" = ", 1)[-1].split(":")[0].strip() for label in kinds}
    files = sorted({f for m in modules if (f := getattr(sys.modules.get(m), "__file__", None))})
    stamps = _file_stamps(files)
    if len(stamps) != len(files):
        return
    content = {
        "sources": _sources(),
        "prefix": sys.prefix,  # another environment has other plugins
        "files": stamps,
        "kinds": {label: sorted(found) for label, found in kinds.items()},
    }
    _write_best_effort(_plugin_kinds_path(), json.dumps(content))


def _write_best_effort(path: Path, text: str) -> None:
    """A cache file written whole (:func:`macrolab.files.atomic_write_text`), or not at all:
    a read-only home just has no cache."""
    from macrolab.files import atomic_write_text

    with contextlib.suppress(OSError):
        atomic_write_text(path, text)


def _plugin_kinds() -> dict[str, list[str]] | None:
    """Entry-point label -> the kinds it registers, if recorded and still fresh; else None."""
    try:
        content = json.loads(_plugin_kinds_path().read_text(encoding="utf-8"))
        files = [entry[0] for entry in content["files"]]
        if content["sources"] != _sources() or content["prefix"] != sys.prefix:
            return None
        if _file_stamps(files) != content["files"]:
            return None
        return {str(label): list(found) for label, found in content["kinds"].items()}
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError):
        return None


def _components() -> list[Any]:
    from macrolab import registry

    return registry.all_components()
