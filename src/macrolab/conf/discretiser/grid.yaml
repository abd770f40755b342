# Product grid over named observation features (the simulator's feature_names).
# Per feature: a list of interior bin edges ([-2, 2] makes 3 bins), or {low, high, bins} for
# uniform bins (values outside low..high fall into the end bins; `section` = the section length).
# Default for the built-in track simulator: where along the section x where across the track x
# which way the car points x how fast it goes (docs/execution.md explains the choice). The lateral
# and speed edges are written for E-Track 5 and scale with the track (`scale:`, docs/tracks.md);
# a simulator without a macrolab track needs plain edges (as grid_racetrack.yaml gives).
# Every other parameter and its default: the signature of macrolab.execution.discretisers.grid
# (the schema `schema/discretiser/grid`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/discretiser/grid@_here_
  - _self_
features:
  progress_frac: {low: 0.0, high: 1.0, bins: 20}   # fraction of the section driven
  # m left of the centreline: E-Track 5's edges (half width 10 m), scaled on another track by
  # its half width / 10 m (on a 10 m-wide track: [-3, -1, 1, 3])
  lateral_m: {edges: [-6.0, -2.0, 2.0, 6.0], scale: half_width}
  heading_error_rad: [-0.1, 0.1]                   # car heading minus track heading
  # m/s: E-Track 5's edges (its R100 bends hold sqrt(mu g R) = 34 m/s with the default car),
  # scaled on another track by its section's tightest bend's sqrt(mu g R) / E-Track 5's
  speed_mps: {edges: [15.0, 25.0, 32.0, 40.0], scale: corner_speed}
