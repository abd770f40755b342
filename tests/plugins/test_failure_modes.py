"""A broken or greedy plugin is reported by name and entry point; everything else keeps working.

Every test installs real throwaway distributions (modules plus a dist-info with
``entry_points.txt``) into a temporary folder and runs a fresh interpreter over it, so the
entry points, the registry and Hydra's plugin scan behave exactly as after ``pip install``.
"""

from __future__ import annotations

from typing import Any

GOOD_PLUGIN = {
    "good_plugin/__init__.py": '"""A working plugin."""\n',
    "good_plugin/components.py": '''
        """Components of the good plugin."""
        from macrolab.registry import register


        @register("learner", "good_learner")
        class GoodLearner:
            """A learner from the good plugin."""

            def __init__(self, *, n_states: int, n_macros: int, temperature: float = 1.0):
                self.shape = (n_states, n_macros)
                self.temperature = temperature
    ''',
    "good_plugin/conf/__init__.py": "",
    "good_plugin/conf/learner/good_learner.yaml": "name: good_learner\ntemperature: 0.5\n",
    "good_plugin/conf/learner/good_learner_typo.yaml": "name: good_learner\ntemprature: 0.5\n",
}

BROKEN_PLUGIN = {
    "broken_plugin/__init__.py": "",
    "broken_plugin/components.py": '''
        from macrolab.registry import register


        @register("learner", "half_registered")
        class HalfRegistered:
            """Registered before the import below fails."""


        import a_module_that_is_not_installed  # noqa: E402,F401
    ''',
}

CLASH_PLUGIN = {
    "clash_plugin/__init__.py": "",
    "clash_plugin/setup.py": '''
        from macrolab.registry import register


        def register_all() -> None:
            """A zero-argument callable entry point."""

            @register("learner", "monte_carlo")
            class NotTheRealMonteCarlo:
                """Claims a built-in name."""

            @register("learner", "clash_extra")
            class ClashExtra:
                """A name nobody else has: kept."""
    ''',
}


def rival(letter: str) -> dict[str, str]:
    """A plugin that claims the learner name ``contested``, as its rival does."""
    return {
        f"{letter}_plugin/__init__.py": f'''
            from macrolab.registry import register


            @register("learner", "contested")
            class Contested:
                """The {letter} plugin's contested learner."""
        '''
    }


def install_all(site: Any) -> None:
    # Installed z first: the winner must not depend on the order on disk.
    site.install("zzz-plugin", rival("zzz"), {"macrolab.plugins": {"z": "zzz_plugin"}})
    site.install("aaa-plugin", rival("aaa"), {"macrolab.plugins": {"a": "aaa_plugin"}})
    site.install(
        "good-plugin",
        GOOD_PLUGIN,
        {
            "macrolab.plugins": {"good": "good_plugin.components"},
            "macrolab.configs": {"good": "good_plugin.conf"},
        },
    )
    site.install(
        "broken-plugin", BROKEN_PLUGIN, {"macrolab.plugins": {"broken": "broken_plugin.components"}}
    )
    site.install(
        "clash-plugin",
        CLASH_PLUGIN,
        {"macrolab.plugins": {"clash": "clash_plugin.setup:register_all"}},
    )


def test_components_lists_plugins_and_warns_once_per_bad_plugin(site: Any) -> None:
    install_all(site)
    result = site.run(module="macrolab.apps.components", args=["--kind", "learner"])
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 3, result.stderr
    broken = next(line for line in warnings if "broken-plugin" in line)
    assert "entry point 'broken = broken_plugin.components'" in broken
    assert "failed to load and is skipped" in broken
    assert "ModuleNotFoundError" in broken and "a_module_that_is_not_installed" in broken
    clash = next(line for line in warnings if "clash-plugin" in line)
    assert "entry point 'clash = clash_plugin.setup:register_all'" in clash
    assert "'monte_carlo', already provided by 'macrolab'" in clash
    rivals = next(line for line in warnings if "zzz-plugin" in line)
    assert "'contested', already provided by 'aaa-plugin'" in rivals
    assert "Traceback" not in result.stderr

    lines = {line.split()[0]: line for line in result.stdout.splitlines()[1:]}
    # The built-ins keep their names and their provider.
    assert "(macrolab)" in lines["monte_carlo"] and "(macrolab)" in lines["q_learning"]
    # Plugin components show their distribution, version and entry point.
    assert "(good-plugin 0.1.0, entry point good = good_plugin.components)" in lines["good_learner"]
    assert "A learner from the good plugin." in lines["good_learner"]
    assert "clash-plugin 0.1.0" in lines["clash_extra"]
    assert "The aaa plugin's contested learner." in lines["contested"]
    # A plugin that failed half-way leaves nothing behind.
    assert "half_registered" not in result.stdout


def test_other_components_build_despite_bad_plugins(site: Any) -> None:
    install_all(site)
    result = site.run(
        """
        import warnings
        from macrolab import registry
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            real = registry.build("learner", {"name": "monte_carlo"}, n_states=3, n_macros=2)
            good = registry.build(
                "learner", {"name": "good_learner", "temperature": 2.0}, n_states=3, n_macros=2
            )
        print(type(real).__module__, type(real).__name__)
        print(good.shape, good.temperature)
        print(sorted(str(w.category.__name__) for w in caught))
        broken = next(w for w in caught if "broken-plugin" in str(w.message))
        print(broken.filename.replace("\\\\", "/").split("/site/")[-1], broken.lineno)
        """,
    )
    assert result.returncode == 0, result.stderr
    real, good, categories, where = result.stdout.splitlines()
    # The warning points at the plugin's own failing line, not at macrolab's loader.
    assert where == "broken_plugin/components.py 9"
    assert real == "macrolab.execution.learners MonteCarlo"
    assert good == "(3, 2) 2.0"
    assert categories == "['PluginWarning', 'PluginWarning', 'PluginWarning']"


def test_components_check_names_the_bad_plugin_config(site: Any) -> None:
    install_all(site)
    result = site.run(module="macrolab.apps.components", args=["--check", "--kind", "learner"])
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    bad = [line for line in lines if line.startswith("error")]
    assert bad == [
        "error  learner=good_learner_typo (from pkg://good_plugin.conf): "
        "learner.good_learner: unknown key 'temprature'; accepted keys: temperature"
    ]
    assert any(
        line.startswith("ok     learner=good_learner (from pkg://good_plugin.conf) -> good_learner")
        for line in lines
    )
    assert "Traceback" not in result.stderr
