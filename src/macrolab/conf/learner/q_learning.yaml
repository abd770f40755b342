# SMDP Q-learning over macros: Q(s,b) += alpha [R + gamma^tau max_b' Q(s',b') - Q(s,b)],
# R the reward discounted over the macro's tau ticks.
# Every parameter and its default: the signature of macrolab.execution.learners.SMDPQLearning
# (the schema `schema/learner/q_learning`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/learner/q_learning@_here_
  - _self_
