"""macrolab: macro-actions learnt from demonstration (PbD) and executed by reinforcement learning.

An implementation of Sung & Cho, "A Method for Learning Macro-Actions for Virtual Characters
Using Programming by Demonstration and Reinforcement Learning", as a declarative experiment
framework: components live in registries (:mod:`macrolab.registry`), experiments are Hydra
configs (``conf/``), runs are tracked in MLflow.
"""

from __future__ import annotations

import contextlib
import sys
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:  # one version source: pyproject.toml's [project] version, as installed
    __version__ = version("macrolab")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

INTERRUPTED_EXIT_CODE = 130  # what a shell reports for a program ended by Ctrl-C


def _interrupt_quietly_while_starting() -> None:
    """In a ``macrolab*`` command, Ctrl-C during its imports (seconds: numba, Hydra, MLflow)
    prints one line and exits 130 rather than a traceback from deep inside an import. The
    command's entry point puts Python's own handler back (:func:`started`); importing macrolab
    as a library changes nothing."""
    import os
    import signal
    import sys
    import threading

    if not os.path.basename(sys.argv[0] if sys.argv else "").startswith("macrolab"):
        return
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return

    def interrupted(signum: int, frame: object) -> None:
        os.write(2, b"interrupted\n")
        os._exit(INTERRUPTED_EXIT_CODE)  # nothing is written yet: nothing to clean up

    signal.signal(signal.SIGINT, interrupted)
    _QUIET[0] = interrupted


_QUIET: list[object] = [None]


def started() -> None:
    """Called by each command's entry point once it runs: Ctrl-C is Python's again."""
    import signal

    if _QUIET[0] is not None and signal.getsignal(signal.SIGINT) is _QUIET[0]:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    _QUIET[0] = None


_interrupt_quietly_while_starting()


#: gymnasium ids of the built-in simulators and their entry points (imported on ``make``).
GYMNASIUM_ENVS: dict[str, str] = {
    "macrolab/TrackDriving-v0": "macrolab.simulators.track_driving.env:make_env",
    "macrolab/PymunkCar-v0": "macrolab.simulators.pymunk_car:make_env",
    "macrolab/HighwayRacetrack-v0": "macrolab.simulators.highway_racetrack:make_env",
}


def _register_gymnasium_envs() -> None:
    """Make ``gymnasium.make("macrolab/TrackDriving-v0")`` (and the other ids of
    :data:`GYMNASIUM_ENVS`) work after ``import macrolab``.

    Only the ids are registered here; a simulator module is imported when its Env is made, so
    ``import macrolab`` does not pay for pymunk or highway-env.
    """
    import gymnasium

    for env_id, entry_point in GYMNASIUM_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


class _RegisterWhenGymnasiumIsImported:
    """An import hook: registers the ids the moment gymnasium is first imported.

    Importing gymnasium takes about 0.5 s, which a command that never makes an env (``--help``,
    ``macrolab-report``) should not pay; any code that makes one imports gymnasium first.
    """

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        import importlib.util

        with contextlib.suppress(ValueError):
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        execute = loader.exec_module

        def exec_module(module: Any) -> None:
            execute(module)
            _register_gymnasium_envs()

        loader.exec_module = exec_module
        return spec


if "gymnasium" in sys.modules:
    _register_gymnasium_envs()
else:
    sys.meta_path.insert(0, _RegisterWhenGymnasiumIsImported())
