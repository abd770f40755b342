# @package _global_
# Learner sweep: the paper's Monte Carlo (Eq. 8) against SMDP Q-learning, both arms.
#   macrolab sweep=learner   |   macrolab experiment=paper sweep=learner
tracking:
  experiment: sweep-learner
hydra:
  sweeper:
    params:
      macros: human_table1,pbd
      learner: monte_carlo,q_learning
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, learner]
