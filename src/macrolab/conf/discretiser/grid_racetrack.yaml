# Product grid for highway-env's racetrack (simulator=highway_racetrack, racetrack-v0):
#   macrolab-train simulator=highway_racetrack discretiser=grid_racetrack library=...
# The track: a 364 m lap, road half width 5 m (two 5 m lanes), bends of R17.5-27.5 with
# straights of 10-58 m between them; the car's speed limit is 40 m/s (max_speed_mps).
# Measured with a centre-line follower (kinematic model): it holds even 40 m/s round the lap,
# its heading error settles at 0.09-0.14 rad in the bends (the kinematic car's body points
# into the bend by its slip angle) and about 0 on the straights; with dynamical: true the
# tyres give up near 20 m/s. 20 x 5 x 5 x 6 = 3000 states.
# Every other parameter and its default: the signature of macrolab.execution.discretisers.grid
# (the schema `schema/discretiser/grid`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/discretiser/grid@_here_
  - _self_
features:
  progress_frac: {low: 0.0, high: 1.0, bins: 20}   # 18 m bins of one lap: 2-4 per bend
  lateral_m: [-3.0, -1.0, 1.0, 3.0]                # m left of the centre line; off the road at |5|
  heading_error_rad: [-0.3, -0.05, 0.05, 0.3]      # aligned | turned as in a bend | sliding out
  speed_mps: [8.0, 14.0, 20.0, 26.0, 32.0]         # 6 bins up to the 40 m/s limit
