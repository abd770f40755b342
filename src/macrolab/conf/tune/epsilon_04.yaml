# @package _global_
# Tuning trial, factor exploration schedule: epsilon 0.4 -> 0 over the same 6,000 episodes.
description: "tune epsilon=0.4"
learner:
  epsilon_start: 0.4
