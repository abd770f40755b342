"""Registries of swappable components, one per kind, filled by built-ins and plugins.

A component is any callable (usually a class) that builds the thing from keyword parameters.
It is registered under a kind and a name::

    from macrolab.registry import register

    @register("distance", "manhattan")
    class Manhattan: ...

and selected from config by that name. Registering also stores a structured-config schema built
from the callable's signature and annotations (:func:`schema_of`) in Hydra's ConfigStore as
``schema/<kind>/<name>``, so ``conf/distance/manhattan.yaml`` holds only
``defaults: [/schema/distance/manhattan@_here_, _self_]`` and the values it changes: the
signature is the one source of every default, and an unknown key or a value of the wrong type
fails in Hydra's own composition. :func:`build` checks the parameters against the signature
again for configs made without Hydra (:func:`check_config` does the same check without
building, so an app can validate every component before any work). What each kind must provide is written down in
:mod:`macrolab.protocols`.

Third-party packages add components through the entry-point group ``macrolab.plugins``
(:data:`ENTRY_POINT_GROUP`): each entry point names a module, imported once (its ``@register``
decorators run), or a zero-argument callable, called once. A plugin that fails to import or
claims a name already taken is reported with a :class:`PluginWarning` naming the plugin and its
entry point (pointing at the plugin's failing line); what a failing plugin registered is taken
out again, and every other component keeps working. Built-in names always win. A plugin's config
files reach Hydra through the entry-point group ``macrolab.configs`` and the search-path plugin
:mod:`hydra_plugins.macrolab_searchpath` (see ``docs/plugins.md``).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import importlib
import inspect
import pathlib
import sys
import types
import typing
import warnings
from collections import abc
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points, packages_distributions
from typing import Any, TypeVar

from macrolab.errors import ConfigError, UnknownComponentError

ENTRY_POINT_GROUP = "macrolab.plugins"
BUILTIN_PROVIDER = "macrolab"

#: The kinds of component, in the order of the paper's stages.
KINDS: tuple[str, ...] = (
    "simulator",
    "demonstrator",
    "distance",
    "selector",
    "discretiser",
    "reward",
    "learner",
    "callback",  # training callbacks (macrolab.execution.callbacks), conf/callbacks/
)

#: Values the program (not the user's config) passes to a component's factory, by kind. A
#: factory receives one only if its signature names it; a config key of the same name is refused
#: with one line, so do not use these names for config parameters of that kind.
CONTEXT_PARAMETERS: dict[str, frozenset[str]] = {
    "simulator": frozenset(),
    "demonstrator": frozenset(),
    "distance": frozenset(),
    "selector": frozenset(),
    # the simulator's observation feature names, in observation order; the section's length in m
    # (None for a simulator without one), for bins given as fractions of the section; how the
    # track compares with E-Track 5 (simulators.common.track_scales), for track-relative bins
    "discretiser": frozenset({"feature_names", "section_length_m", "track_scales"}),
    # the section's length in m (None without one), for rewards that charge the distance left
    "reward": frozenset({"section_length_m"}),
    # the discretiser's state count and the macro library's size
    "learner": frozenset({"n_states", "n_macros"}),
    "callback": frozenset(),
}

#: Modules whose import registers the built-in components of each kind.
BUILTIN_MODULES: dict[str, tuple[str, ...]] = {
    "simulator": ("macrolab.simulators",),
    "demonstrator": ("macrolab.demonstrations.demonstrators",),
    "distance": ("macrolab.generation.distances",),
    "selector": ("macrolab.generation.selectors",),
    "discretiser": ("macrolab.execution.discretisers",),
    "reward": ("macrolab.execution.rewards",),
    "learner": ("macrolab.execution.learners",),
    "callback": ("macrolab.execution.callbacks",),
}

T = TypeVar("T", bound=Callable[..., Any])


class PluginWarning(UserWarning):
    """A plugin could not be loaded, or claimed a name that was already taken."""


@dataclass(frozen=True)
class Component:
    """One registered component: what builds it and who provides it."""

    kind: str
    name: str
    factory: Callable[..., Any]
    provider: str
    entry_point: str | None = None

    @property
    def summary(self) -> str:
        """The first line of the factory's docstring."""
        # the factory's own docstring: inspect.getdoc would show a base class's for a class
        doc = inspect.cleandoc(self.factory.__doc__) if self.factory.__doc__ else ""
        return doc.splitlines()[0] if doc else ""


class Registry:
    """The components of one kind, by name."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._components: dict[str, Component] = {}

    def add(self, component: Component) -> None:
        """Add a component; a name already taken keeps its first owner and warns."""
        existing = self._components.get(component.name)
        if existing is not None and existing.factory is not component.factory:
            where = f" (entry point {component.entry_point!r})" if component.entry_point else ""
            warnings.warn(
                f"plugin {component.provider!r}{where} registers {self.kind} "
                f"{component.name!r}, already provided by {existing.provider!r}; "
                f"keeping {existing.provider!r}'s",
                PluginWarning,
                stacklevel=3,
            )
            return
        self._components[component.name] = component

    def get(self, name: str) -> Component:
        """The component called ``name``, or an :class:`UnknownComponentError` listing all."""
        try:
            return self._components[name]
        except KeyError:
            known = ", ".join(sorted(self._components)) or "(none)"
            raise UnknownComponentError(
                f"unknown {self.kind} {name!r}; known {self.kind} names: {known}"
            ) from None

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._components)

    def __iter__(self) -> Iterator[Component]:
        return iter(sorted(self._components.values(), key=lambda c: c.name))

    def __contains__(self, name: object) -> bool:
        return name in self._components


_REGISTRIES: dict[str, Registry] = {kind: Registry(kind) for kind in KINDS}
_loaded_builtins: set[str] = set()
_plugins_loaded = False
_current_provider: tuple[str, str | None] = (BUILTIN_PROVIDER, None)


def register(kind: str, name: str) -> Callable[[T], T]:
    """Decorator registering a component factory under ``kind`` and ``name``.

    The provider is found from where the factory is defined: code under ``macrolab`` is
    built in; other code is attributed to the plugin whose entry point is being loaded (or the
    :func:`provider` block), else to the installed distribution owning its module, so a plugin
    imported early (for example by Hydra, for its config package) is still named correctly.
    Built-ins of the kind are registered before any other component, so they keep their names.
    """
    registry = _registry(kind)

    def decorator(factory: T) -> T:
        provider, entry_point = _provider_of(factory)
        if provider != BUILTIN_PROVIDER:
            _load_builtins(kind)
        component = Component(kind, name, factory, provider, entry_point)
        registry.add(component)
        if registry._components.get(name) is component:
            store_schema(component)
        return factory

    return decorator


def registry(kind: str) -> Registry:
    """The fully loaded registry of ``kind``: its built-ins and every plugin (not the other
    kinds' built-ins: ``macrolab-generate`` needs only distances and selectors)."""
    load_kinds((kind,))
    return _registry(kind)


def get(kind: str, name: str) -> Component:
    """Look up one component by kind and name."""
    return registry(kind).get(name)


def all_components() -> list[Component]:
    """Every registered component of every kind, built-ins and plugins."""
    return [component for kind in KINDS for component in registry(kind)]


def loaded_components() -> list[Component]:
    """The components registered so far, of every kind, loading nothing more."""
    return [component for kind in KINDS for component in _registry(kind)]


def is_plugin(kind: str, name: str) -> bool:
    """Whether the component ``name`` of ``kind`` comes from a plugin (not from macrolab)."""
    return get(kind, name).provider != BUILTIN_PROVIDER


def build(kind: str, config: Mapping[str, Any], **context: Any) -> Any:
    """Build a component from its config node (``name`` plus parameters).

    ``context`` holds values the caller supplies rather than the user (for example the
    simulator a discretiser reads feature names from); they are passed only where the
    factory's signature accepts them. Parameters are checked against the signature first, so a
    misspelt or missing key stops with one line naming it.
    """
    params = dict(config)
    name = params.pop("name", None)
    if not isinstance(name, str):
        raise ConfigError(f"{kind}: missing 'name' (one of: {', '.join(registry(kind).names())})")
    component = get(kind, name)
    accepted = _accepted_parameters(component.factory)
    if accepted is not None:
        context = {key: value for key, value in context.items() if key in accepted}
        check_parameters(f"{kind}.{name}", component.factory, params, supplied=set(context))
    clash = sorted(set(params) & set(context))
    if clash:
        raise ConfigError(
            f"{kind}.{name}: key {clash[0]!r} is supplied by macrolab at build time and cannot "
            "be set in the config"
        )
    return component.factory(**params, **context)


def check_config(
    kind: str,
    config: Mapping[str, Any],
    *,
    supplied: set[str] = frozenset(),  # type: ignore[assignment]
) -> Component:
    """Check a config node against its component without building it; return the component.

    ``supplied`` names the parameters the program will pass as context (see :func:`build`).
    Apps call this for every component before any work, so a plugin's config that does not fit
    its component's signature stops the run with one line before anything is computed.
    """
    params = dict(config)
    name = params.pop("name", None)
    if not isinstance(name, str):
        raise ConfigError(f"{kind}: missing 'name' (one of: {', '.join(registry(kind).names())})")
    component = get(kind, name)
    check_parameters(f"{kind}.{name}", component.factory, params, supplied=supplied)
    return component


def check_parameters(
    where: str,
    factory: Callable[..., Any],
    params: Mapping[str, Any],
    *,
    supplied: set[str] = frozenset(),  # type: ignore[assignment]
) -> None:
    """Raise :class:`ConfigError` if ``params`` do not fit ``factory``'s signature."""
    accepted = _accepted_parameters(factory)
    if accepted is None:
        return
    signature = inspect.signature(factory)
    for key in params:
        if key not in accepted:
            choices = ", ".join(sorted(set(accepted) - supplied)) or "(none)"
            raise ConfigError(f"{where}: unknown key {key!r}; accepted keys: {choices}")
    missing = [
        parameter.name
        for parameter in signature.parameters.values()
        if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)
        and parameter.default is parameter.empty
        and parameter.name not in params
        and parameter.name not in supplied
    ]
    if missing:  # every one at once, not one per run
        keys = ", ".join(repr(name) for name in missing)
        raise ConfigError(f"{where}: missing required key{'s' if len(missing) > 1 else ''} {keys}")
    for key, value in params.items():
        parameter = signature.parameters.get(key)
        if parameter is not None and not _fits_number(parameter, value):
            kind, _, name = where.partition(".")  # the key as the user writes it: reward.<key>
            raise ConfigError(f"{kind}.{key} must be a number, got {value!r} ({kind} {name!r})")


_NUMBER_ANNOTATIONS = {"float", "int", "float | None", "int | None", "int | float"}


def _fits_number(parameter: inspect.Parameter, value: Any) -> bool:
    """False when ``parameter`` takes a number (by its annotation, or a numeric default) and
    ``value`` is not one (``reward.off_track_penalty=abc``): one line, not a TypeError later."""
    annotation = parameter.annotation
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    default = parameter.default
    numeric_default = isinstance(default, int | float) and not isinstance(default, bool)
    if text not in _NUMBER_ANNOTATIONS and not numeric_default:
        return True
    if value is None:
        return "None" in text or default is None
    return isinstance(value, int | float) and not isinstance(value, bool)


def _accepted_parameters(factory: Callable[..., Any]) -> set[str] | None:
    """Keyword parameters ``factory`` accepts, or None if it takes ``**kwargs``."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return None
    names: set[str] = set()
    for parameter in signature.parameters.values():
        if parameter.kind is parameter.VAR_KEYWORD:
            return None
        if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
            names.add(parameter.name)
    return names


def _provider_of(factory: Callable[..., Any]) -> tuple[str, str | None]:
    """Who provides ``factory``: (distribution or ``macrolab``, entry point label or None)."""
    module = getattr(factory, "__module__", None) or ""
    if module == BUILTIN_PROVIDER or module.startswith(BUILTIN_PROVIDER + "."):
        return BUILTIN_PROVIDER, None
    if _current_provider != (BUILTIN_PROVIDER, None):
        return _current_provider
    top = module.split(".", 1)[0]
    distributions = _packages_distributions().get(top, [])
    if not distributions:
        return top or "unknown", None
    distribution = distributions[0]
    for entry_point in entry_points(group=ENTRY_POINT_GROUP):
        if entry_point.dist is not None and entry_point.dist.name == distribution:
            return distribution, f"{entry_point.name} = {entry_point.value}"
    return distribution, None


@functools.cache
def _packages_distributions() -> Mapping[str, list[str]]:
    """Top-level module -> distributions (cached: scanning every installed package is slow)."""
    return packages_distributions()


def _registry(kind: str) -> Registry:
    try:
        return _REGISTRIES[kind]
    except KeyError:
        raise UnknownComponentError(
            f"unknown component kind {kind!r}; known kinds: {', '.join(KINDS)}"
        ) from None


def _load_builtins(kind: str) -> None:
    if kind in _loaded_builtins:
        return
    _loaded_builtins.add(kind)
    for module in BUILTIN_MODULES.get(kind, ()):
        importlib.import_module(module)


def load_plugins(*, force: bool = False) -> None:
    """Import every built-in component and every plugin entry point once (again with
    ``force``, e.g. after an install).

    Built-ins load first; plugins then in the order of their distribution and entry-point
    names, so when two plugins claim one name the same one wins on every machine.
    """
    for kind in KINDS:
        _load_builtins(kind)
    _load_entry_points(lambda label: True, force=force)


def load_kinds(kinds: abc.Iterable[str], *, force: bool = False) -> None:
    """Import the built-ins of ``kinds``, then the plugin entry points once: all an app that
    composes only those kinds needs (a plugin registering another kind loads that kind's
    built-ins first, in :func:`register`, so built-in names still win). With
    :func:`know_plugin_kinds`, a plugin known to register none of ``kinds`` is not imported."""
    wanted = set()
    for kind in kinds:
        _registry(kind)  # an unknown kind is one line
        _load_builtins(kind)
        wanted.add(kind)

    def accept(label: str) -> bool:
        known = _plugin_kinds
        return known is None or label not in known or bool(wanted & known[label])

    _load_entry_points(accept, force=force)


def know_plugin_kinds(kinds: Mapping[str, abc.Iterable[str]] | None) -> None:
    """Tell the registry which kinds each plugin entry point (``name = value``) registers, as
    recorded by an earlier process (:mod:`macrolab.apps.schemas`); None: not known."""
    global _plugin_kinds
    _plugin_kinds = None if kinds is None else {k: frozenset(v) for k, v in kinds.items()}


_plugin_kinds: dict[str, frozenset[str]] | None = None
_loaded_entry_points: set[str] = set()


def plugins_loaded() -> bool:
    """Whether every plugin entry point has been imported."""
    return _plugins_loaded


def _load_entry_points(accept: Callable[[str], bool], *, force: bool) -> None:
    """Import the entry points not imported yet that ``accept`` takes, in a stable order."""
    global _plugins_loaded
    if _plugins_loaded and not force:
        return
    if force:
        _loaded_entry_points.clear()
        _packages_distributions.cache_clear()
        _sorted_entry_points.cache_clear()
    every = True
    for entry_point in _sorted_entry_points():
        label = f"{entry_point.name} = {entry_point.value}"
        if label in _loaded_entry_points:
            continue
        if not accept(label):
            every = False
            continue
        _loaded_entry_points.add(label)
        _load_entry_point(entry_point)
    _plugins_loaded = every


@functools.cache
def _sorted_entry_points() -> tuple[EntryPoint, ...]:
    points = entry_points(group=ENTRY_POINT_GROUP)
    return tuple(sorted(points, key=lambda ep: (_distribution_name(ep), ep.name)))


def _distribution_name(entry_point: EntryPoint) -> str:
    return entry_point.dist.name if entry_point.dist is not None else entry_point.name


def _load_entry_point(entry_point: EntryPoint) -> None:
    global _current_provider
    provider = _distribution_name(entry_point)
    label = f"{entry_point.name} = {entry_point.value}"
    previous = _current_provider
    _current_provider = (provider, label)
    before = {kind: set(_registry(kind)._components) for kind in KINDS}
    try:
        loaded = entry_point.load()
        if callable(loaded) and not inspect.ismodule(loaded):
            loaded()
    except Exception as error:  # a broken plugin must not take the others down
        # What a half-imported plugin registered may be broken too: take it all back out.
        for kind in KINDS:
            for name in set(_registry(kind)._components) - before[kind]:
                del _registry(kind)._components[name]
        filename, lineno = _failing_line(error)
        warnings.warn_explicit(
            f"plugin {provider!r} (entry point {label!r}) failed to load and is skipped: "
            f"{type(error).__name__}: {' '.join(str(error).split())}",
            PluginWarning,
            filename,
            lineno,
        )
    finally:
        _current_provider = previous


def _failing_line(error: BaseException) -> tuple[str, int]:
    """Where a plugin failed: the innermost traceback frame outside the import machinery.

    The warning then points at the plugin's own line (Python prints it beneath), which is
    what its author needs to see.
    """
    filename, lineno = __file__, 0
    frame = error.__traceback__
    while frame is not None:
        name = frame.tb_frame.f_code.co_filename
        if not name.startswith("<") and "importlib" not in name and name != __file__:
            filename, lineno = name, frame.tb_lineno
        frame = frame.tb_next
    return filename, lineno


@contextlib.contextmanager
def provider(name: str, entry_point: str | None = None) -> Iterator[None]:
    """Attribute registrations inside the block to ``name`` (used by tests and loaders)."""
    global _current_provider
    previous = _current_provider
    _current_provider = (name, entry_point)
    try:
        yield
    finally:
        _current_provider = previous


# -- structured-config schemas from signatures ----------------------------------------------

#: The ConfigStore group of the schemas: ``schema/<kind>/<name>`` (a component's YAML puts it
#: first in its defaults list, ``- /schema/<kind>/<name>@_here_``).
SCHEMA_GROUP = "schema"

_SCALARS = (int, float, bool, str, pathlib.Path)


def schema_of(
    factory: Callable[..., Any],
    *,
    name: str | None = None,
    exclude: frozenset[str] = frozenset(),
    title: str | None = None,
    home: str = __name__,
) -> type | None:
    """A dataclass whose fields are ``factory``'s keyword parameters (hydra-zen's
    ``builds(..., populate_full_signature=True)``, without its ``_target_``).

    Each field keeps the parameter's default (``???`` where it has none, so Hydra reports it
    as a missing value; a dataclass instance, such as a car's parameters, as the mapping of
    its fields) and its annotation as far as OmegaConf types it (int, float, bool, str,
    Path, Optional, lists, string-keyed dicts; anything else is ``Any``). ``name`` adds a
    ``name`` field with that default (a component's registry name); ``exclude`` leaves out the
    parameters the program supplies. The class is ``<title>Schema`` in module ``home``
    (picklable by name). None when ``factory`` takes ``**kwargs``: its keys cannot be listed,
    so its config stays a plain mapping that :func:`build` checks.
    """
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
        return None
    hints = _type_hints(factory)
    fields: list[tuple[str, Any, Any]] = []
    if name is not None:
        fields.append(("name", str, dataclasses.field(default=name)))
    for parameter in signature.parameters.values():
        if parameter.kind not in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
            continue
        if parameter.name in exclude or parameter.name == "name":
            continue
        default = parameter.default
        if default is parameter.empty:
            default = "???"  # omegaconf.MISSING
        elif dataclasses.is_dataclass(default) and not isinstance(default, type):
            default = dataclasses.asdict(default)  # a parameters dataclass: its fields' defaults
        if not _representable(default):
            continue  # an object as default: not a config value, the factory keeps it
        annotation = _schema_type(hints.get(parameter.name, Any))
        if isinstance(default, tuple | list | dict):
            value = _plain(default)
            spec = dataclasses.field(default_factory=lambda value=value: copy.deepcopy(value))
        else:
            spec = dataclasses.field(default=default)
        fields.append((parameter.name, annotation, spec))
    title = title or "".join(part.capitalize() for part in (name or factory.__name__).split("_"))
    schema = dataclasses.make_dataclass(f"{title}Schema", fields)
    schema.__doc__ = f"Config schema of {factory.__module__}.{factory.__qualname__}."
    # A composed config refers to its schema classes and is pickled to the launcher's workers:
    # each class is an attribute of its home module (found again there by __getattr__).
    schema.__module__ = home
    setattr(sys.modules[home], schema.__name__, schema)
    return schema


def __getattr__(name: str) -> Any:
    """A component's schema class, made by registering it (a worker unpickling a config asks
    for ``macrolab.registry.<Kind><Name>Schema`` before anything is registered in it)."""
    if name.endswith("Schema") and not name.startswith("_"):
        load_plugins()
        if name in globals():
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def store_schema(component: Component) -> None:
    """Store ``component``'s schema in Hydra's ConfigStore as ``schema/<kind>/<name>``."""
    from hydra.core.config_store import ConfigStore

    title = "".join(part.capitalize() for part in f"{component.kind}_{component.name}".split("_"))
    schema = schema_of(
        component.factory,
        name=component.name,
        exclude=CONTEXT_PARAMETERS.get(component.kind, frozenset()),
        title=title,
    )
    if schema is not None:
        ConfigStore.instance().store(
            group=f"{SCHEMA_GROUP}/{component.kind}", name=component.name, node=schema
        )


def load_config_file(path: str | pathlib.Path) -> dict[str, Any]:
    """A component's config file read without Hydra's composition (``conf/<kind>/<name>.yaml``):
    the values of the schemas its ``defaults`` list names (``/schema/<kind>/<name>@_here_``,
    that is, the component's signature), then the file's own values over them."""
    from omegaconf import OmegaConf

    node = OmegaConf.load(str(path))
    defaults = node.pop("defaults", []) if "defaults" in node else []
    merged = OmegaConf.create()
    for entry in defaults:
        if not isinstance(entry, str) or not entry.startswith(f"/{SCHEMA_GROUP}/"):
            continue  # _self_ (the file's values come last either way)
        kind, _, name = entry.removeprefix(f"/{SCHEMA_GROUP}/").split("@")[0].partition("/")
        get(kind, name)  # registers it, which makes its schema class (store_schema)
        title = "".join(part.capitalize() for part in f"{kind}_{name}".split("_"))
        schema = globals().get(f"{title}Schema")  # the very class composed configs refer to
        if schema is not None:
            merged = OmegaConf.merge(merged, OmegaConf.structured(schema))
    return dict(OmegaConf.to_container(OmegaConf.merge(merged, node), resolve=True))  # type: ignore[arg-type]


def _type_hints(factory: Callable[..., Any]) -> dict[str, Any]:
    """``factory``'s parameter annotations as objects; a name that cannot be resolved is Any."""
    target = factory.__init__ if inspect.isclass(factory) else factory  # type: ignore[misc]
    try:
        return typing.get_type_hints(target)
    except Exception:  # noqa: BLE001 - a TYPE_CHECKING-only name: resolve one at a time
        module = sys.modules.get(getattr(factory, "__module__", ""), None)
        namespace = dict(vars(module)) if module is not None else {}
        hints: dict[str, Any] = {}
        for key, text in getattr(target, "__annotations__", {}).items():
            try:
                hints[key] = eval(text, namespace) if isinstance(text, str) else text  # noqa: S307
            except Exception:  # noqa: BLE001
                hints[key] = Any
        return hints


def _schema_type(annotation: Any) -> Any:
    """The nearest type OmegaConf can check for ``annotation`` (Any where there is none)."""
    if annotation in _SCALARS or annotation is Any:
        return annotation
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        kept = [arg for arg in args if arg is not type(None)]
        optional = len(kept) < len(args)
        if set(kept) == {int, float}:
            kept = [float]  # a whole number is a number too
        inner = _schema_type(kept[0]) if len(kept) == 1 else Any
        return typing.Optional[inner] if optional and inner is not Any else inner  # noqa: UP045
    if origin is typing.Literal:
        kinds = {type(arg) for arg in args}
        return kinds.pop() if len(kinds) == 1 and kinds <= set(_SCALARS) else Any
    if origin in (list, tuple, set, frozenset, abc.Sequence, abc.MutableSequence, abc.Set):
        items = {arg for arg in args if arg is not Ellipsis}
        item = _schema_type(items.pop()) if len(items) == 1 else Any
        return list[item]  # type: ignore[valid-type]
    if origin in (dict, abc.Mapping, abc.MutableMapping):
        if args and args[0] is not str:
            return Any
        return dict[str, _schema_type(args[1]) if args else Any]  # type: ignore[misc]
    return Any


def _representable(value: Any) -> bool:
    """Whether ``value`` can be a config value (None, a scalar, or containers of them)."""
    if value is None or isinstance(value, _SCALARS):
        return True
    if isinstance(value, tuple | list):
        return all(_representable(item) for item in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _representable(v) for k, v in value.items())
    return False


def _plain(value: Any) -> Any:
    """Tuples as lists, recursively (OmegaConf stores sequences as lists)."""
    if isinstance(value, tuple | list):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value
