"""The ``macrolab.plugins`` entry point: importing this module registers every component.

Keeping registration here rather than in ``macrolab_tslib/__init__.py`` keeps the package
light for Hydra, which imports ``macrolab_tslib.conf`` (and so ``macrolab_tslib``) at start-up.
"""

from macrolab_tslib import discretisers, distances, selectors  # noqa: F401
