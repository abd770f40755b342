"""macrolab-tslib: an example macrolab plugin built on maintained time-series libraries.

Components (registered by :mod:`macrolab_tslib.components`, the ``macrolab.plugins`` entry
point; configs in :mod:`macrolab_tslib.conf`, the ``macrolab.configs`` entry point):

- distance ``tslib_dtw``: dynamic time warping on the tick series, by dtaidistance's C library;
- selector ``medoid_kcenter``: farthest-first (k-center) selection seeded at a sample medoid
  instead of the first candidate;
- discretiser ``kmeans_vq``: states are the nearest of k centroids fitted by k-means on named
  observation features (vector quantisation), for state spaces a grid covers badly.

This module stays import-light on purpose: Hydra imports the config package
(``macrolab_tslib.conf``) at start-up, and that imports this file first.
"""

__version__ = "0.1.0"
