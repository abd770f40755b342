"""macrolab-torcs: TORCS 1.3.7 as a macrolab simulator (``simulator=torcs``,
``macrolab/Torcs-v0``), driven in lockstep by its own SCR-protocol robot.

The components are registered by :mod:`macrolab_torcs.components` (the ``macrolab.plugins``
entry point); this package stays light because Hydra imports it for its configs.
"""

__version__ = "0.1.0"
