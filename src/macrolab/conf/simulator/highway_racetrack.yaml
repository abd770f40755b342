# highway-env's racetrack-v0 behind macrolab's driving interface (macrolab.simulators.highway_racetrack).
# One env.step() is one 20 ms tick: highway-env runs at policy_frequency 50 Hz with
# simulation_frequency_hz integration steps per second (a multiple of 50). No other vehicles.
# Action mapping: acceleration = accel * max_accel_mps2 - brake * max_brake_mps2 (braking stops,
# never reverses); front-wheel angle = steer * max_steering_rad, positive steer = left.
name: highway_racetrack
env_id: racetrack-v0          # or racetrack-v1 / racetrack-large-v0 / racetrack-oval-v0 ...
start_m: 0.0                  # section start, m along the road centre line (0 = start of the long straight)
end_m: null                   # section end; null = drive `laps` whole laps from start_m
laps: 1
start_speed_mps: 0.0
max_accel_mps2: 5.0           # highway-env's default acceleration range is +-5 m/s^2
max_brake_mps2: 5.0
max_steering_rad: 0.7853981633974483   # pi/4, highway-env's default steering range
max_speed_mps: 40.0           # highway-env's Vehicle.MAX_SPEED
simulation_frequency_hz: 50   # 50 = one 20 ms integration step per tick
dynamical: false              # true: highway-env's dynamic bicycle model (tyre slip) instead of kinematics
terminate_off_track: true
off_track_margin_m: 0.0       # |lateral| > road half-width (5 m) + margin is off the track
max_time_s: 120.0             # truncate an episode after this long
lookahead_m: [25.0, 50.0, 100.0]  # curvature observed this far ahead (same names as track_driving)
render_mode: null             # rgb_array | human
screen_size_px: 600
