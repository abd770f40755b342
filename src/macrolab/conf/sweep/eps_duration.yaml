# @package _global_
# eps_Duration sweep: the longest PbD macro candidate (ms).
#   macrolab sweep=eps_duration   |   macrolab experiment=paper sweep=eps_duration
tracking:
  experiment: sweep-eps-duration
hydra:
  sweeper:
    params:
      macros: pbd
      eps_duration_ms: 500,1000,1500,2500
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.eps_duration_ms]
