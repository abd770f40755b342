# @package _global_
# Tuning trial, factor off-track penalty.
description: "tune penalty=50"
reward:
  off_track_penalty: 50
