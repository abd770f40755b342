"""The one way macrolab's command-line apps are made Hydra apps.

Every app composes from the configs shipped inside the package (``pkg://macrolab.conf``, which
the repository's top-level ``conf/`` links to), so it behaves the same from an editable install,
from a plain ``pip install .`` and from any working directory. User errors raised inside the
task end the run with one line (see :mod:`macrolab.errors`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import hydra
from omegaconf import DictConfig

from macrolab.errors import exit_on_user_error

CONFIG_PATH = "pkg://macrolab.conf"
VERSION_BASE = "1.3"


def hydra_app(config_name: str) -> Callable[[Callable[[DictConfig], Any]], Callable[[], Any]]:
    """Turn ``task(cfg)`` into a Hydra entry point composing ``conf/<config_name>.yaml``."""

    def decorator(task: Callable[[DictConfig], Any]) -> Callable[[], Any]:
        return hydra.main(
            version_base=VERSION_BASE, config_path=CONFIG_PATH, config_name=config_name
        )(exit_on_user_error(task))

    return decorator
