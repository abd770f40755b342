# A grid whose bins for the features given as a bin count are equal-frequency bins fitted
# before training: on the demonstrator's per-tick values when `demonstrations` names a demo file,
# else on the decision-point observations of `fit_episodes` episodes of random macros.
# Features given as edges or {low, high, bins} stay fixed.
# Every other parameter and its default: the signature of macrolab.execution.discretisers.QuantileDiscretiser
# (the schema `schema/discretiser/quantile`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/discretiser/quantile@_here_
  - _self_
features:
  progress_frac: {low: 0.0, high: 1.0, bins: 20}
  lateral_m: 5
  heading_error_rad: [-0.1, 0.1]   # fixed: demonstration files record no heading error
  speed_mps: 5
