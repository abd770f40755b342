# @package _global_
# Guided exploration sweep: the share of training episodes that drive the guide (a searched macro
# sequence a policy over the learner's states can follow), both arms; 0 is the paper's method
# (docs/experiment.md, "Guided exploration").
#   macrolab sweep=guide   |   macrolab experiment=paper sweep=guide
tracking:
  experiment: sweep-guide
hydra:
  sweeper:
    params:
      macros: human_table1,pbd
      training.guide_share: 0,0.05,0.2
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.training.guide_share]
