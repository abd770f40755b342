# highway-env's racetrack-v0 behind macrolab's driving interface (macrolab.simulators.highway_racetrack;
# docs/simulators_pymunk_highway.md). One env.step() is one 20 ms tick: highway-env runs with
# policy_frequency 50 Hz and simulation_frequency_hz integration steps per second. No traffic.
# Action mapping: acceleration = accel * max_accel_mps2 - brake * max_brake_mps2 (braking stops,
# never reverses; max_speed_mps is a hard cap); front-wheel angle = steer * max_steering_rad,
# positive steer = left. Every parameter and its default: the signature of HighwayRacetrackEnv
# and the noise keys (the schema `schema/simulator/highway_racetrack`, made from them).
defaults:
  - /schema/simulator/highway_racetrack@_here_
  - _self_
