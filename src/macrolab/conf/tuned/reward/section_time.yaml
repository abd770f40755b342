# The main job's values for reward=section_time: config.yaml picks tuned/<kind>/<choice>
# when it exists, so any other reward, a plugin's too, keeps its own defaults.
# The reward (docs/experiment.md, "Why this reward"): metres gained per tick, discounted by the
# learner's gamma = 0.99 per 20 ms tick (a horizon of about 2 s), and a penalty for leaving the
# track. The Monte Carlo learner (Eq. 8) with an undiscounted time-cost reward learns to drive
# slowly: exploration crashes make every fast state look bad in the average of returns; a short
# horizon values the speed the next macros reach. For the same reason the penalty is small (25,
# about one second of progress at speed): with 50 the PbD agent was 0.36 s slower on held-out
# seeds 5-9 and one human-defined seed of ten left the track.
progress_per_m: 1.0
off_track_penalty: 25.0
