"""Hydra configs of macrolab-torcs: simulator=torcs, experiment=paper_torcs.

Importing it registers the resolver ``experiment=paper_torcs`` resumes with
(:mod:`macrolab_torcs.resume`): Hydra imports this package in every process that composes a
job.
"""

from macrolab_torcs import resume as _resume  # noqa: F401  (registers the resolver)
