# @package _global_
# The PbD arm's own setting, picked by the tuning protocol (docs/experiment.md, "Equal tuning
# budget"; seeds 0-2): the trials whose level won on that arm, on experiment=paper_untuned.
defaults:
  - epsilon_04
  - gamma_098
  - penalty_50
  - tilings_1
  - _self_
description: "tuned own pbd: epsilon=0.4 + gamma=0.98 + penalty=50 + tilings=1"
