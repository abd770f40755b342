# K distinct candidates uniformly at random (from seed): the baseline.
# Every parameter and its default: the signature of macrolab.generation.selectors.RandomSelector
# (the schema `schema/selector/random`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/selector/random@_here_
  - _self_
