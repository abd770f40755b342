# Segmentation of tick logs into primitive actions (macrolab.demonstrations.segmentation).
quantisation: device   # round ticks to the paper's device scale first (wheel 0.1, pedals 0.02)
tolerance: 0.0         # within a primitive each movement varies by at most this (normalised)
min_duration_ms: 60    # shorter holds are absorbed into the closest neighbour
max_duration_ms: null  # longer holds are split (null: never)
