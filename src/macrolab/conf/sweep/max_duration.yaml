# @package _global_
# Long-hold sweep: split the demonstration's holds longer than this (ms) into equal pieces, so
# that macro candidates (at most eps_Duration long) can contain them; null keeps the paper's
# rule, under which a hold longer than eps_Duration is in no candidate (docs/experiment.md,
# "A fourth round"). Add 'demo_seed=range(0,12)' to see how much depends on the demonstration.
#   macrolab sweep=max_duration   |   macrolab experiment=paper sweep=max_duration
tracking:
  experiment: sweep-max-duration
hydra:
  sweeper:
    params:
      macros: pbd
      segmentation.max_duration_ms: null,1500,1000,750
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.segmentation.max_duration_ms]
