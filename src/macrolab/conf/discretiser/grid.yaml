# Product grid over named observation features (the simulator's feature_names).
# Per feature: a list of interior bin edges ([-2, 2] makes 3 bins), or {low, high, bins} for
# uniform bins (values outside low..high fall into the end bins; `section` = the section length).
# Default for the built-in track simulator: where along the section x where across the track x
# which way the car points x how fast it goes (docs/execution.md explains the choice).
name: grid
features:
  progress_frac: {low: 0.0, high: 1.0, bins: 20}   # fraction of the section driven
  lateral_m: [-6.0, -2.0, 2.0, 6.0]                # m left of the centreline (track half width 10 m)
  heading_error_rad: [-0.1, 0.1]                   # car heading minus track heading
  speed_mps: [15.0, 25.0, 32.0, 40.0]              # an R100 bend holds about 34 m/s
# Tile coding: bin each observation by this many offset copies of the grid (1: a plain grid;
# docs/execution.md, "Discretisers").
tilings: 1
