# The built-in simulator: a bicycle-model car on a TORCS track, one 20 ms tick per step
# (gymnasium id macrolab/TrackDriving-v0). Every key is documented in docs/simulators.md.
# Every parameter and its default: the signature of macrolab.simulators.track_driving.env
# .TrackDrivingEnv, the noise keys, and simulator.car's CarParameters (the schema
# `schema/simulator/track_driving`, made from them; `macrolab-components --params` lists them).
defaults:
  - /schema/simulator/track_driving@_here_
  - _self_
