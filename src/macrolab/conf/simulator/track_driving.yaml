# The built-in simulator: a bicycle-model car on a TORCS track, one 20 ms tick per step
# (gymnasium id macrolab/TrackDriving-v0). Every key is documented in docs/simulators.md.
name: track_driving
track: e_track_5              # built-in name (conf/tracks/) or a path to a .yaml / TORCS .xml
section: null                 # a named section of the track; overrides start_m / end_m
start_m: 0.0                  # episode start, metres along the track from the start line
end_m: null                   # episode end; null = drive `laps` whole laps from start_m
laps: 1
start_speed_mps: 0.0          # TORCS races start from rest
start_lateral_m: 0.0          # + left of the centreline
off_track_margin_m: 0.0       # the car's centre may go this far past the edge
terminate_off_track: true     # false: drive on, on grass (less grip, more drag)
max_time_s: null              # null = 30 s + 1 s per 5 m of section
lookahead_m: [25.0, 50.0, 100.0]   # curvature_ahead_<d>m_1pm features
action_noise_std: {}          # e.g. {steer: 0.02}: Gaussian per tick, by movement name
observation_noise_std: {}     # e.g. {lateral_m: 0.1}: Gaussian, by feature name
start_noise_std: {}           # keys lateral_m, speed_mps, heading_rad
render_mode: null             # rgb_array | human
render_size_px: 600
car:                          # a TORCS-like car (TORCS car1-trb1 class); see docs/simulators.md
  mass_kg: 1150.0
  yaw_inertia_kgm2: 1800.0
  cg_to_front_m: 1.25
  cg_to_rear_m: 1.35
  cg_height_m: 0.35
  mu: 1.2                     # R100 at sqrt(mu g R) = 34 m/s
  rear_grip_ratio: 1.1        # > 1: the front slides first at the limit (runs wide)
  tyre_b: 14.0                # Pacejka lateral: peak at 8.5 deg slip
  tyre_c: 1.4                 #   sliding at 81% of the peak beyond it
  tyre_e: 0.0
  power_w: 200000.0           # at the wheels, rear-wheel drive: top speed 73 m/s
  max_drive_force_n: 8000.0
  engine_brake_force_n: 1000.0
  max_brake_force_n: 15000.0
  brake_front_share: 0.6
  air_density_kgpm3: 1.2
  drag_area_m2: 0.8
  rolling_coefficient: 0.015
  steer_lock_rad: 0.366       # TORCS steerLock (21 deg)
  steer_rate_radps: 6.283185307179586   # TORCS: 360 deg/s
  off_track_grip: 0.6
  off_track_rolling: 5.0
  substeps: 2                 # integration steps per tick
  blend_speed_mps: 6.0        # below: kinematic bicycle blend (start from rest)
