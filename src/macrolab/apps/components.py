"""``macrolab-components``: list every registered component by kind, with its provider.

Built-in components show ``(macrolab)``; a plugin's show its distribution, version and entry
point, e.g. ``(macrolab-tslib 0.1.0, entry point tslib = macrolab_tslib.components)``. A plugin
that failed to load or claimed a taken name is reported as a ``warning:`` line on stderr; the
listing of everything else goes on.

``--params`` adds each component's config keys and defaults (from its signature).
``--check`` composes every config file of every kind's group (macrolab's own and each installed
plugin's config package) and checks it against its component's signature, one line per config;
it exits with status 2 if any does not fit. Plugin authors run it after adding a config file.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from macrolab import registry
from macrolab.errors import USER_ERROR_EXIT_CODE, MacrolabError, exit_on_user_error


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad option is one ``error:`` line (exit 2), not the usage text."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise MacrolabError(f"{message} (see macrolab-components --help)")


@exit_on_user_error
def main(argv: list[str] | None = None) -> int:
    """Print the registered components, grouped by kind (``--kind`` narrows to one)."""
    import macrolab

    parser = _OneLineParser(prog="macrolab-components", description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=registry.KINDS, help="only this kind")
    parser.add_argument(
        "--params",
        action="store_true",
        help="also list each component's config keys with their defaults",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="compose every config of each kind's group and check it against its component",
    )
    args = parser.parse_args(argv)
    kinds = [args.kind] if args.kind else list(registry.KINDS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", registry.PluginWarning)
        registry.load_plugins()  # the command's imports (numpy, numba, plugins): seconds
    macrolab.started()
    _print_warnings(caught)
    if args.check:
        return check_configs(kinds)
    for kind in kinds:
        print(f"{kind}:")
        components = list(registry.registry(kind))
        if not components:
            print("  (none)")
        width = max((len(c.name) for c in components), default=0)
        for component in components:
            summary = f"  {component.summary}" if component.summary else ""
            print(f"  {component.name:<{width}}  ({origin(component)}){summary}")
            if args.params:
                for line in parameter_lines(kind, component):
                    print(f"  {'':<{width}}    {line}")
    return 0


def parameter_lines(kind: str, component: registry.Component) -> list[str]:
    """``key = default`` (or ``key (required)``) per config key of the component's factory.

    Keys macrolab passes at build time (:data:`macrolab.protocols.CONTEXT_PARAMETERS`) are
    left out: they are not the user's to set.
    """
    import inspect

    from macrolab.protocols import CONTEXT_PARAMETERS

    try:
        signature = inspect.signature(component.factory)
    except (TypeError, ValueError):
        return ["(parameters not inspectable)"]
    lines = []
    for parameter in signature.parameters.values():
        if parameter.name in CONTEXT_PARAMETERS.get(kind, ()) or parameter.name == "self":
            continue
        if parameter.kind is parameter.VAR_KEYWORD:
            lines.append(f"**{parameter.name} (any key)")
        elif parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
            if parameter.default is parameter.empty:
                lines.append(f"{parameter.name} (required)")
            else:
                lines.append(f"{parameter.name} = {parameter.default!r}")
    return lines or ["(no parameters)"]


def origin(component: registry.Component) -> str:
    """Where a component comes from: ``macrolab``, or ``dist version, entry point ...``."""
    if component.provider == registry.BUILTIN_PROVIDER:
        return component.provider
    text = component.provider
    with contextlib.suppress(PackageNotFoundError, ValueError):
        text += f" {version(component.provider)}"
    if component.entry_point:
        text += f", entry point {component.entry_point}"
    return text


def check_configs(kinds: list[str]) -> int:
    """Check every config file of ``kinds`` against its component; 0 if all fit, else 2."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from macrolab.protocols import CONTEXT_PARAMETERS

    failures = 0
    GlobalHydra.instance().clear()
    with (
        warnings.catch_warnings(record=True) as caught,
        initialize_config_module(config_module="macrolab.conf", version_base="1.3"),
    ):
        warnings.simplefilter("always", registry.PluginWarning)
        loader = GlobalHydra.instance().config_loader()
        sources = _plugin_config_sources()
        for kind in kinds:
            options = loader.get_group_options(kind)
            configured, failed = set(), set()
            for option in options:
                where = f"{kind}={option}" + sources.get(f"{kind}/{option}", "")
                try:
                    composed = compose(overrides=[f"+{kind}={option}"])[kind]
                    # A required value (???) is the user's to give on the command line.
                    required = sorted(OmegaConf.missing_keys(composed))
                    node: Any = OmegaConf.to_container(composed, resolve=True)
                    component = registry.check_config(
                        kind, node, supplied=set(CONTEXT_PARAMETERS.get(kind, ()))
                    )
                except MacrolabError as error:
                    failures += 1
                    failed.add(option)
                    print(f"error  {where}: {' '.join(str(error).split())}")
                    continue
                except Exception as error:  # a YAML that Hydra cannot compose
                    failures += 1
                    failed.add(option)
                    print(f"error  {where}: {type(error).__name__}: {' '.join(str(error).split())}")
                    continue
                configured.add(component.name)
                needs = f"; needs {', '.join(f'{key}=...' for key in required)}" if required else ""
                print(f"ok     {where} -> {component.name} ({origin(component)}){needs}")
            for name in registry.registry(kind).names():
                if name not in configured and name not in failed:
                    print(f"note   {kind} {name!r} has no config file {kind}/{name}.yaml")
    _print_warnings(caught)
    return USER_ERROR_EXIT_CODE if failures else 0


def _plugin_config_sources() -> dict[str, str]:
    """``kind/option`` -> `` (from pkg://package)`` for config files that plugins ship.

    A plugin file that an earlier search-path entry (macrolab's own configs, or a plugin
    sorted before it) already provides is never used: it is reported as a warning.
    """
    from hydra_plugins.macrolab_searchpath import plugin_config_paths

    sources = dict.fromkeys(_config_files("macrolab.conf"), "")
    for path in plugin_config_paths(warn=False):
        for key in _config_files(path.package):
            if key in sources:
                owner = sources[key].removeprefix(" (from ").removesuffix(")") or "macrolab"
                print(
                    f"warning: plugin {path.distribution!r} ships {key}.yaml, but {owner} "
                    f"provides it first, so {path.search_path}'s is never used: rename it",
                    file=sys.stderr,
                )
                continue
            sources[key] = f" (from {path.search_path})"
    return sources


def _config_files(package: str) -> list[str]:
    """``kind/option`` for each ``<kind>/<option>.yaml`` in a config package."""
    from importlib import resources

    root = resources.files(package)
    found = []
    for kind in registry.KINDS:
        group = root.joinpath(kind)
        if group.is_dir():
            found += [
                f"{kind}/{entry.name.removesuffix('.yaml')}"
                for entry in group.iterdir()
                if entry.name.endswith(".yaml")
            ]
    return sorted(found)


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    seen: set[str] = set()
    for warning in caught:
        if not issubclass(warning.category, registry.PluginWarning):
            continue
        text = " ".join(str(warning.message).split())
        if text not in seen:
            seen.add(text)
            print(f"warning: {text}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
