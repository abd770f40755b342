# Someone else's telemetry CSV: time, steer, throttle, brake under their names and scales.
#   demonstrator=telemetry demonstrator.path=my_export.csv telemetry@demonstrator.mapping=sim_racing_60hz
defaults:
  - /schema/demonstrator/telemetry@_here_
  - /telemetry@mapping: sim_racing_60hz
  - _self_
