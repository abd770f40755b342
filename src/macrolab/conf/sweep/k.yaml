# @package _global_
# eps_Macro-Action sweep: how many PbD macros (K). The PbD arm only (K does not change the
# human-defined library); its reference is the human-defined arm of the main job or the paper run.
#   macrolab sweep=k                      # the main job's settings
#   macrolab experiment=paper sweep=k     # the paper's settings
tracking:
  experiment: sweep-k
hydra:
  sweeper:
    params:
      macros: pbd
      k: 10,20,40,80
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.k]
