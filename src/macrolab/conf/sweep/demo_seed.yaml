# @package _global_
# Demonstration sweep: other demonstrations by the same driver (demo_seed), PbD macros from each.
# Maximin is deterministic, so one demonstration gives one library for every seed; this sweep
# shows how much the result owes to the demonstration drawn (docs/experiment.md, "Does the PbD
# agent beat its demonstrator?", measured with these 12 demonstrations x 3 seeds).
#   macrolab sweep=demo_seed   |   macrolab experiment=paper sweep=demo_seed
tracking:
  experiment: sweep-demo-seed
hydra:
  sweeper:
    params:
      macros: pbd
      demo_seed: range(0,12)
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.demo_seed]
