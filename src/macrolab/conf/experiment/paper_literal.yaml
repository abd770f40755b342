# @package _global_
# The paper as written (Sung & Cho, Sections 3-4) wherever it says something, and the minimal
# documented choice wherever it is silent (docs/experiment.md, "experiment=paper_literal"):
#   macrolab experiment=paper_literal
# Against experiment=paper (the adapted method), it turns off every deviation we made:
#   - Diff on the paper's device units (wheel 40..60, pedals 50..100), not rescaled by the range
#     the driver used (macros.movement_scale: device; `none` = normalised units, the switch);
#   - candidates from one race, as the paper's 2,034 (macros.candidate_races: 1; null = all 10);
#   - Q the plain mean of the returns (Eq. 8) in one table: no tiles, every-visit, gamma 1;
#   - max-Q execution (Section 3.3) with the minimal exploration the paper implies: none beyond
#     Q starting at 0 and ties broken at random (epsilon 0); with a time cost every return is
#     negative, so a macro never tried in a state (Q = 0) is tried before any tried one;
#   - a time-based reward: minus the elapsed time, and a penalty for leaving the track that
#     makes every finish beat every crash (100 > 1 /s x the 60 s episode limit). The paper
#     names no reward; the time is what its experiment measures.
# Reported as it comes out (docs/experiment.md), even where an arm cannot finish.
defaults:
  - paper
  - override /reward: time_only
  - override /discretiser: grid

description: "The paper as written: Diff on device units, candidates from one race, Eq. 8 in one table, gamma 1, max-Q, a time reward"

tracking:
  experiment: paper-literal

macros:
  movement_scale: device
  candidate_races: 1

discretiser:
  tilings: 1

reward:
  time_cost_per_s: 1.0
  off_track_penalty: 100.0
  finish_bonus: 0.0

learner:
  gamma: 1.0
  step_size: null
  first_visit: false
  initial_q: 0.0
  epsilon_start: 0.0
  epsilon_end: 0.0
  exploration: epsilon_greedy
  ucb_c: 0.0
