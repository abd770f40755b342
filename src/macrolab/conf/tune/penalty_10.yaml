# @package _global_
# Tuning trial, factor off-track penalty.
description: "tune penalty=10"
reward:
  off_track_penalty: 10
