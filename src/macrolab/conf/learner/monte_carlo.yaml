# Monte Carlo control, the paper's Eq. 8: Q(s, b) = average of the returns after (s, b),
# Q starting at 0, incremental means. Epsilon-greedy with random tie-breaking.
# Every parameter and its default: the signature of macrolab.execution.learners.MonteCarlo
# (the schema `schema/learner/monte_carlo`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/learner/monte_carlo@_here_
  - _self_
