"""Hydra configs of macrolab-torcs: simulator=torcs, experiment=paper_torcs."""
