# The paper's Diff (Eq. 4): Euclidean distance of the zero-padded tick series,
# computed exactly on the run-length form. No parameters.
# Every parameter and its default: the signature of macrolab.generation.distances.Diff
# (the schema `schema/distance/diff`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/distance/diff@_here_
  - _self_
