# A pymunk rigid-body car on a macrolab track whose edges are static walls
# (macrolab.simulators.pymunk_car). Hitting a wall is the failure: pymunk solves the contact
# (it costs speed), info["off_track"] reports it, and it ends the episode unless
# terminate_off_track is false. One env.step() is one 20 ms tick of `substeps` pymunk steps.
# Car defaults: the built-in track_driving simulator's TORCS car1-trb1-like car (1,150 kg,
# 200 kW, mu 1.2, 21 deg lock), but with a linear-to-saturation tyre and drive on both axles.
name: pymunk
track: e_track_5              # built-in name (conf/tracks/) or a path to a .yaml / TORCS .xml track
section: null                 # a named section of the track (overrides start_m / end_m)
start_m: 0.0                  # section start, m along the centre line
end_m: null                   # section end; null = drive `laps` whole laps from start_m
laps: 1
start_speed_mps: 0.0
# chassis
mass_kg: 1150.0
yaw_inertia_kgm2: 1800.0
length_m: 4.6
width_m: 1.95
wheelbase_m: 2.6
cg_to_front_m: 1.25
# tyres: linear up to the friction circle mu * axle load, per axle
mu: 1.2
rear_grip_factor: 1.1         # > 1: over the limit the car pushes wide instead of spinning
cornering_stiffness_front_npr: 80000.0
cornering_stiffness_rear_npr: 90000.0
max_steer_rad: 0.366          # TORCS steerLock, 21 deg
steer_rate_radps: 6.283185307179586   # 360 deg/s, as TORCS
# drivetrain, brakes, resistances
max_drive_force_n: 8000.0
engine_power_w: 200000.0
drive_bias_front: 0.5         # 0 = rear-wheel drive
max_brake_force_n: 15000.0
brake_bias_front: 0.6
drag_area_m2: 0.8             # CdA
air_density_kgpm3: 1.2
rolling_resistance: 0.015
# simulation
substeps: 4                   # pymunk steps per 20 ms tick (5 ms each)
wall_offset_m: 0.0            # walls this far outside the track edges
wall_elasticity: 0.3
wall_friction: 0.5
terminate_off_track: true     # a wall hit ends the episode
max_time_s: 300.0
lookahead_m: [25.0, 50.0, 100.0]  # curvature observed this far ahead (same names as track_driving)
render_mode: null             # rgb_array | human
screen_size_px: 600
