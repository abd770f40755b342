"""Hydra configs shipped with the package (the repository's top-level ``conf/`` links here).

Importing it (as Hydra does to compose from ``pkg://macrolab.conf``) registers the resolver
``${macrolab.cwd:}``: the folder the app was started in (Hydra 1.2+ does not change it), for
apps that need no other ``paths`` (macrolab-generate and -train find the main job's database).
The schemas the config files name first in their defaults lists (``schema/...``) are stored in
Hydra's ConfigStore by the search-path plugin :mod:`hydra_plugins.macrolab_searchpath` when Hydra
sets up to compose these configs (importing this package stays cheap: tracks and wrappers read
files from it).
"""

import os

from omegaconf import OmegaConf

OmegaConf.register_new_resolver("macrolab.cwd", os.getcwd, replace=True)
