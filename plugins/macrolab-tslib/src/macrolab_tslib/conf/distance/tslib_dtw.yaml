# DTW on the tick series by dtaidistance (plugin macrolab-tslib). Parameters: see
# macrolab_tslib.distances.TslibDTW. Use: macrolab-generate distance=tslib_dtw
name: tslib_dtw
window_ticks: null   # Sakoe-Chiba band half-width in ticks; null = unconstrained
psi_ticks: 0         # ticks at either end that may be skipped for free (psi-relaxation)
penalty: 0.0         # cost per non-diagonal warping step
parallel: false      # OpenMP threads for the full matrix (selector=kmedoids)
