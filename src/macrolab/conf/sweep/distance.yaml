# @package _global_
# Distance sweep: the paper's Diff against DTW (PbD arm; DTW selection takes longer).
#   macrolab sweep=distance   |   macrolab experiment=paper sweep=distance
tracking:
  experiment: sweep-distance
hydra:
  sweeper:
    params:
      macros: pbd
      distance: diff,dtw
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, distance]
