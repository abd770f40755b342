"""Hydra configs shipped with the package (the repository's top-level ``conf/`` links here).

Importing it (as Hydra does to compose from ``pkg://macrolab.conf``) fills Hydra's ConfigStore
with the schemas the config files name first in their defaults lists
(:func:`macrolab.apps.schemas.store_schemas`), and registers the resolver ``${macrolab.cwd:}``:
the folder the app was started in (Hydra 1.2+ does not change it), for apps that need no other
``paths`` (macrolab-generate and -train find the main job's database).
"""

import os

from omegaconf import OmegaConf

from macrolab.apps.schemas import store_schemas

OmegaConf.register_new_resolver("macrolab.cwd", os.getcwd, replace=True)
store_schemas()
