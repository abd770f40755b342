# For analogue telemetry (a real wheel and pedals jitter): device-scale rounding, then holds
# that wander by up to one wheel unit / 5 pedal units are one primitive, at least 100 ms each,
# at most 1.5 s (eps_Duration) so every hold can be part of a macro candidate.
quantisation: device
tolerance: {steer: 0.1, accel: 0.1, brake: 0.1}
min_duration_ms: 100
max_duration_ms: 1500
