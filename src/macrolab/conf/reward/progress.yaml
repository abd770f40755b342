# Progress along the track per tick (rewards speed), minus a penalty for leaving the track.
# Every parameter and its default: the signature of macrolab.execution.rewards.progress
# (the schema `schema/reward/progress`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/reward/progress@_here_
  - _self_
