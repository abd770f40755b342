# k-medoids (FasterPAM, the kmedoids package) on the N x N float32 distance matrix.
# Every parameter and its default: the signature of macrolab.generation.selectors.KMedoids
# (the schema `schema/selector/kmedoids`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/selector/kmedoids@_here_
  - _self_
