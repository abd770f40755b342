# Dynamic time warping on the tick series (20 ms ticks): tolerant of timing differences.
# Every parameter and its default: the signature of macrolab.generation.distances.DTW
# (the schema `schema/distance/dtw`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/distance/dtw@_here_
  - _self_
