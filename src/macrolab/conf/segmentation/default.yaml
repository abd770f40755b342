# Segmentation of tick logs into primitive actions (macrolab.demonstrations.segmentation).
# Ticks are rounded to a grid first, then consecutive ticks whose movements stay within the
# tolerance are one primitive; holds shorter than min_duration_ms join their closest neighbour.
quantisation:          # step per movement, normalised units ('device' = whole device units:
  steer: 0.01          #   wheel 0.1, pedals 0.02; 'none' = no rounding). 0.01 = 0.1 wheel unit
  accel: 0.02          #   one pedal unit of the paper's 50..100 scale
  brake: 0.02
tolerance: 0.0         # within a primitive each movement varies by at most this (normalised)
min_duration_ms: 60    # shorter holds are absorbed into the closest neighbour (0 = keep all)
max_duration_ms: null  # longer holds are split into equal pieces (null: never)
