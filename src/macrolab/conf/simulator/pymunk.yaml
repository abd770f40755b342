# A pymunk rigid-body car on a track whose edges are static walls (macrolab.simulators.pymunk_car;
# docs/simulators_pymunk_highway.md). Touching a wall is the failure: pymunk solves the contact
# (it costs speed), info["off_track"] reports it, and it ends the episode unless
# terminate_off_track is false. One env.step() is one 20 ms tick of car.substeps pymunk steps.
# Keys, names and defaults follow simulator=track_driving wherever the quantity is the same.
name: pymunk
track: e_track_5              # built-in name (conf/tracks/) or a path to a .yaml / TORCS .xml
section: null                 # a named section of the track; overrides start_m / end_m
start_m: 0.0                  # episode start, metres along the track from the start line
end_m: null                   # episode end; null = drive `laps` whole laps from start_m
laps: 1
start_speed_mps: 0.0
start_lateral_m: 0.0          # + left of the centreline
terminate_off_track: true     # false: bounce off / scrape along the wall and drive on
max_time_s: null              # null = 30 s + 1 s per 5 m of section
lookahead_m: [25.0, 50.0, 100.0]   # curvature_ahead_<d>m_1pm features
action_noise_std: {}          # e.g. {steer: 0.02}: Gaussian per tick, by movement name
observation_noise_std: {}     # e.g. {lateral_m: 0.1}: Gaussian, by feature name
start_noise_std: {}           # keys lateral_m, speed_mps, heading_rad
wall_offset_m: 0.0            # walls this far outside the track edges
wall_elasticity: 0.3          # pymunk contact properties of the walls
wall_friction: 0.5
render_mode: null             # rgb_array | human
render_size_px: 600
car:                          # track_driving's TORCS car1-trb1-like car, with a linear tyre
  mass_kg: 1150.0
  yaw_inertia_kgm2: 1800.0
  cg_to_front_m: 1.25
  cg_to_rear_m: 1.35
  cg_height_m: 0.35           # longitudinal load transfer (0: none)
  length_m: 4.6               # the chassis box that hits the walls
  width_m: 1.95
  mu: 1.2                     # R100 at sqrt(mu g R) = 34 m/s
  rear_grip_ratio: 1.1        # > 1: the front slides first at the limit (runs wide)
  cornering_stiffness_front_npr: 80000.0   # lateral force per rad of slip, linear up to grip
  cornering_stiffness_rear_npr: 90000.0
  power_w: 200000.0
  max_drive_force_n: 8000.0
  drive_front_share: 0.5      # 0 = rear-wheel drive (spins easily with this tyre model)
  engine_brake_force_n: 1000.0
  max_brake_force_n: 15000.0
  brake_front_share: 0.6
  air_density_kgpm3: 1.2
  drag_area_m2: 0.8
  rolling_coefficient: 0.015
  steer_lock_rad: 0.366       # TORCS steerLock (21 deg)
  steer_rate_radps: 6.283185307179586   # TORCS: 360 deg/s
  substeps: 4                 # pymunk steps per tick (5 ms each)
