# Minus the elapsed time per tick and a penalty for leaving the track; no progress shaping.
# Every parameter and its default: the signature of macrolab.execution.rewards.time_only
# (the schema `schema/reward/time_only`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/reward/time_only@_here_
  - _self_
