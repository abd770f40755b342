# Finish the section as fast as possible without leaving the track (docs/execution.md):
# r = -time_cost_per_s * dt + progress_per_m * d(progress) - off_track_penalty [left the track]
#     + finish_bonus [crossed the end]. A finished run's return is progress_per_m * L - time_cost * T.
name: section_time
time_cost_per_s: 1.0
progress_per_m: 0.1
off_track_penalty: 100.0    # > time_cost_per_s * training.max_episode_s: any finish beats any crash
finish_bonus: 0.0
