# @package _global_
# Tuning trial, factor gamma (per 20 ms tick).
description: "tune gamma=0.98"
learner:
  gamma: 0.98
