# A typical sim-racing telemetry export at 60 Hz (one row per sample):
#   Time (s), SteeringAngle (wheel degrees, 900 deg wheel, positive = right), Throttle and
#   Brake (percent), Speed (km/h), Lap (lap counter). Edit the column names and scales to match
#   your tool's export; see docs/demonstrations.md.
delimiter: ","
skip_rows: 0              # lines before the header
skip_after_header: 0      # e.g. 1 for a units row under the header
time: {column: Time, unit: s}
race_column: null         # a column whose change starts a new race (e.g. a session id)
lap_column: Lap
resample: hold            # hold: the input in effect at each tick's start; linear: interpolate
movements:
  steer: {column: SteeringAngle, from: [450, -450]}   # +450 deg (right lock) -> -1, -450 -> +1
  accel: {column: Throttle, from: [0, 100]}
  brake: {column: Brake, from: [0, 100]}
states:
  speed_mps: {column: Speed, scale: 0.2777778}        # km/h -> m/s
