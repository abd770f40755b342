# Minus the elapsed time per tick and a penalty for leaving the track; no progress shaping.
name: time_only
time_cost_per_s: 1.0
off_track_penalty: 100.0
finish_bonus: 0.0
