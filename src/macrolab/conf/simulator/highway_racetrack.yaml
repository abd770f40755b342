# highway-env's racetrack-v0 behind macrolab's driving interface (macrolab.simulators.highway_racetrack;
# docs/simulators_pymunk_highway.md). One env.step() is one 20 ms tick: highway-env runs with
# policy_frequency 50 Hz and simulation_frequency_hz integration steps per second. No traffic.
# Action mapping: acceleration = accel * max_accel_mps2 - brake * max_brake_mps2 (braking stops,
# never reverses; max_speed_mps is a hard cap); front-wheel angle = steer * max_steering_rad,
# positive steer = left. Keys and feature names follow simulator=track_driving where they can.
name: highway_racetrack
env_id: racetrack-v0          # or racetrack-v1 / racetrack-large-v0 / racetrack-oval-v0 ...
start_m: 0.0                  # episode start, m along the road centre line (0 = start of the long straight)
end_m: null                   # episode end; null = drive `laps` whole laps (364.15 m each) from start_m
laps: 1
start_speed_mps: 0.0
start_lateral_m: 0.0          # + left of the centre line
off_track_margin_m: 0.0       # |lateral| > road half-width (5 m) + margin is off the track
terminate_off_track: true
max_time_s: null              # null = 30 s + 1 s per 5 m of section
lookahead_m: [25.0, 50.0, 100.0]   # curvature_ahead_<d>m_1pm features
action_noise_std: {}          # e.g. {steer: 0.02}: Gaussian per tick, by movement name
observation_noise_std: {}     # e.g. {lateral_m: 0.1}: Gaussian, by feature name
start_noise_std: {}           # keys lateral_m, speed_mps, heading_rad
max_accel_mps2: 5.0           # highway-env's default acceleration range is +-5 m/s^2
max_brake_mps2: 5.0
max_steering_rad: 0.7853981633974483   # pi/4, highway-env's default steering range
max_speed_mps: 40.0           # highway-env's Vehicle.MAX_SPEED
simulation_frequency_hz: 50   # a multiple of 50; 50 = one 20 ms integration step per tick
dynamical: false              # true: highway-env's dynamic bicycle model (tyre slip)
render_mode: null             # rgb_array | human
render_size_px: 600
