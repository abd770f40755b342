# Farthest-first selection seeded at a sample medoid (plugin macrolab-tslib).
# Use: macrolab-generate selector=medoid_kcenter
name: medoid_kcenter
sample_size: 32      # candidates drawn (from the run's seed) to locate the medoid
progress: false      # progress bar over the distance rows
