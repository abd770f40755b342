# @package _global_
# Tuning trial, factor tilings: one plain grid (the paper's Q-table) instead of 4 tilings.
description: "tune tilings=1"
discretiser:
  tilings: 1
