# @package _global_
# The shared setting the tuning protocol picks for both arms (docs/experiment.md, "Equal tuning
# budget"; seeds 0-2): per factor, the level best on the mean over the two arms relative to
# their base trials, on experiment=paper_untuned. experiment=paper is this setting.
defaults:
  - epsilon_04
  - penalty_50
  - tilings_1
  - _self_
description: "tuned shared: epsilon=0.4 + penalty=50 + tilings=1"
