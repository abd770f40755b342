# @package _global_
# Tuning trial, factor reward: a time-based reward (minus the elapsed time, penalty 100 for
# leaving the track) instead of progress per metre.
defaults:
  - override /reward: time_only
description: "tune reward=time_only"
