# @package _global_
# Tuning trial, factor gamma (per 20 ms tick).
description: "tune gamma=1.0"
learner:
  gamma: 1.0
