# @package _global_
# The human-defined arm's own setting, picked by the tuning protocol (docs/experiment.md, "Equal
# tuning budget"; seeds 0-2): the trials whose level won on that arm, on experiment=paper_untuned.
defaults:
  - library_alt
  - penalty_50
  - _self_
description: "tuned own human: library=alternative + penalty=50"
