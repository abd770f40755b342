"""Hydra finds plugin configs by group name after install, and only in macrolab's apps.

The throwaway distributions are real folders with a dist-info and ``entry_points.txt``; the
search-path plugin is the one Hydra discovers in ``hydra_plugins``.
"""

from __future__ import annotations

import json
from typing import Any

from hydra._internal.config_search_path_impl import ConfigSearchPathImpl

from hydra_plugins.macrolab_searchpath import (
    CONFIG_ENTRY_POINT_GROUP,
    MACROLAB_CONFIG_PATH,
    MacrolabSearchPathPlugin,
    plugin_config_paths,
)
from macrolab import registry

SCALED_DISTANCE = {
    "scaled_plugin/__init__.py": '''
        """Registers at import: Hydra imports this package first, for its configs."""
        from macrolab.generation.distances import Diff
        from macrolab.registry import register


        @register("distance", "scaled_diff")
        class ScaledDiff(Diff):
            """Diff times a constant."""

            def __init__(self, scale: float = 1.0) -> None:
                self.scale = scale

            def fill_row(self, spans, i, first, out):
                super().fill_row(spans, i, first, out)
                out[first:] *= self.scale
    ''',
    "scaled_plugin/conf/__init__.py": "",
    "scaled_plugin/conf/distance/scaled_diff.yaml": "name: scaled_diff\nscale: 2.0\n",
    "scaled_plugin/conf/distance/scaled_typo.yaml": "name: scaled_diff\nscael: 2.0\n",
    # A plugin must not be able to change what a built-in config name means.
    "scaled_plugin/conf/distance/diff.yaml": "name: scaled_diff\nscale: 100.0\n",
}


def install_scaled(site: Any) -> None:
    site.install(
        "scaled-plugin",
        SCALED_DISTANCE,
        {
            "macrolab.plugins": {"scaled": "scaled_plugin"},
            CONFIG_ENTRY_POINT_GROUP: {"scaled": "scaled_plugin.conf"},
        },
        version="2.1.0",
    )


def test_search_path_gets_plugin_configs_only_for_macrolab(site: Any, monkeypatch) -> None:
    install_scaled(site)
    monkeypatch.syspath_prepend(str(site.path))
    plugin = MacrolabSearchPathPlugin()

    other = ConfigSearchPathImpl()
    other.append("main", "pkg://some_other_app.conf")
    plugin.manipulate_search_path(other)
    assert [element.path for element in other.get_path()] == ["pkg://some_other_app.conf"]

    ours = ConfigSearchPathImpl()
    ours.append("main", MACROLAB_CONFIG_PATH)
    plugin.manipulate_search_path(ours)
    plugin.manipulate_search_path(ours)  # idempotent
    elements = [(element.provider, element.path) for element in ours.get_path()]
    assert elements[0] == ("main", MACROLAB_CONFIG_PATH)  # built-ins first: never shadowed
    assert elements.count(("macrolab-plugin:scaled-plugin", "pkg://scaled_plugin.conf")) == 1


def test_user_selects_plugin_config_by_name_and_builtins_win(site: Any) -> None:
    install_scaled(site)
    result = site.run(
        """
        import json
        from hydra import compose, initialize_config_module
        from macrolab import registry
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            plugin = compose("generate", overrides=["distance=scaled_diff"])
            builtin = compose("generate", overrides=["distance=diff"])
        component = registry.get("distance", "scaled_diff")
        print(json.dumps({
            "plugin": dict(plugin.distance),
            "builtin": dict(builtin.distance),
            "provider": component.provider,
            "entry_point": component.entry_point,
        }))
        """
    )
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    assert found["plugin"] == {"name": "scaled_diff", "scale": 2.0}
    assert found["builtin"] == {"name": "diff"}
    # Imported early by Hydra (for its configs), still attributed to its distribution.
    assert found["provider"] == "scaled-plugin"
    assert found["entry_point"] == "scaled = scaled_plugin"


def test_macrolab_generate_with_a_bad_plugin_config_stops_with_one_line(site: Any) -> None:
    install_scaled(site)
    bad = site.run(module="macrolab.apps.generate", args=["distance=scaled_typo"])
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "error: distance.scaled_diff: unknown key 'scael'; accepted keys: scale"
    ]
    assert not (site.path / "outputs").exists()  # stopped before any work: nothing written


def test_components_check_reports_a_shadowed_plugin_config(site: Any) -> None:
    install_scaled(site)
    result = site.run(module="macrolab.apps.components", args=["--check", "--kind", "distance"])
    assert result.returncode == 2  # scaled_typo does not fit
    assert (
        "warning: plugin 'scaled-plugin' ships distance/diff.yaml, but macrolab provides it "
        "first, so pkg://scaled_plugin.conf's is never used: rename it"
    ) in result.stderr.splitlines()
    assert "ok     distance=diff -> diff (macrolab)" in result.stdout.splitlines()


UNUSABLE_CONFIG_PACKAGES = {
    # configs in a plain folder: Hydra's pkg:// source needs an __init__.py
    "noinit": (
        {"noinit_plugin/__init__.py": "", "noinit_plugin/conf/distance/x.yaml": "name: x\n"},
        "'noinit_plugin.conf' has no __init__.py",
    ),
    # the package's own import fails
    "boom": (
        {
            "boom_plugin/__init__.py": "raise RuntimeError('boom at import')\n",
            "boom_plugin/conf/__init__.py": "",
        },
        "importing 'boom_plugin.conf' failed: RuntimeError: boom at import",
    ),
    # the entry point names a package that is not there
    "missing": ({"missing_plugin/__init__.py": ""}, "no module named 'missing_plugin.conf'"),
}


def test_unusable_config_packages_warn_and_the_rest_composes(site: Any) -> None:
    install_scaled(site)
    for key, (files, _) in UNUSABLE_CONFIG_PACKAGES.items():
        site.install(
            f"{key}-plugin", files, {CONFIG_ENTRY_POINT_GROUP: {"cfg": f"{key}_plugin.conf"}}
        )
    result = site.run(
        """
        from hydra import compose, initialize_config_module
        with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
            print(compose("generate", overrides=["distance=scaled_diff"]).distance.name)
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "scaled_diff"
    for key, (_, problem) in UNUSABLE_CONFIG_PACKAGES.items():
        warnings = [line for line in result.stderr.splitlines() if f"'{key}-plugin'" in line]
        assert len(warnings) == 1, result.stderr
        assert "PluginWarning" in warnings[0]
        assert (
            f"plugin '{key}-plugin' (entry point 'cfg = {key}_plugin.conf' in group "
            f"'macrolab.configs'): its configs are skipped: {problem}"
        ) in warnings[0]


def test_plugin_config_paths_lists_installed_packages(site: Any, monkeypatch) -> None:
    install_scaled(site)
    monkeypatch.syspath_prepend(str(site.path))
    paths = {path.distribution: path for path in plugin_config_paths()}
    assert paths["scaled-plugin"].package == "scaled_plugin.conf"
    assert paths["scaled-plugin"].entry_point == "scaled = scaled_plugin.conf"
    assert registry.ENTRY_POINT_GROUP == "macrolab.plugins"
