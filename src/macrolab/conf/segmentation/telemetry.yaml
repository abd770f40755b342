# For analogue telemetry (a real wheel and pedals jitter): rounded to the default grid, then a
# hold may wander by up to 0.02 of the wheel (0.2 device units) and 0.06 of a pedal (3 units)
# and still be one primitive; at least 100 ms each, at most 1.5 s (eps_Duration), so every
# hold can be part of a macro candidate.
quantisation: {steer: 0.01, accel: 0.02, brake: 0.02}
tolerance: {steer: 0.02, accel: 0.06, brake: 0.06}
min_duration_ms: 100
max_duration_ms: 1500
