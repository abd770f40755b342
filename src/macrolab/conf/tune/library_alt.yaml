# @package _global_
# Tuning trial, factor library reading (one per arm, each applies to its own arm only):
#   human-defined: Table 1's wheel read on the pedals' device scale, w=40/60 = +-0.2 of full
#     lock (macros.device_wheel_lock: 50) instead of full lock;
#   PbD: Diff on the paper's device units (macros.movement_scale: device) instead of each
#     movement scaled by the range the driver used.
description: "tune library=alternative"
macros:
  device_wheel_lock: 50
  movement_scale: device
