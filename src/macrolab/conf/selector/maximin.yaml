# The paper's Maximin selection (Eq. 5-7): b1 = the first candidate, then greedy farthest point.
# Every parameter and its default: the signature of macrolab.generation.selectors.Maximin
# (the schema `schema/selector/maximin`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/selector/maximin@_here_
  - _self_
