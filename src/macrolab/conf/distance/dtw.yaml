# Dynamic time warping on the tick series (20 ms ticks): tolerant of timing differences.
name: dtw
# Sakoe-Chiba band half-width in ticks (widened to the length difference); null = unconstrained.
window_ticks: null
