# Progress along the track per tick (rewards speed), minus a penalty for leaving the track.
name: progress
progress_per_m: 0.1
off_track_penalty: 100.0
finish_bonus: 0.0
