# The main job's values for learner=monte_carlo: config.yaml picks tuned/<kind>/<choice> when it
# exists, so any other learner, a plugin's too, keeps its own defaults.
# A discount of 0.99 per 20 ms tick (a horizon of about 2 s, see tuned/reward/progress.yaml),
# epsilon 0.2 -> 0 over 6,000 of the 8,000 episodes.
gamma: 0.99
epsilon_start: 0.2
epsilon_end: 0.0
epsilon_decay_episodes: 6000
