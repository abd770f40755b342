"""Hydra configs of macrolab-tslib: <group>/<name>.yaml, found through macrolab.configs."""
