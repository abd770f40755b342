# @package _global_
# Demonstrator sweep: how skilled the driver is whose demonstration the PbD macros come from.
# Each skill records its own demonstration, so the report gives each group its own demonstrator
# time and how the PbD agent compares with it (docs/experiment.md, "Does the PbD agent beat its
# demonstrator?").
#   macrolab sweep=demonstrator_skill   |   macrolab experiment=paper sweep=demonstrator_skill
tracking:
  experiment: sweep-demonstrator-skill
hydra:
  sweeper:
    params:
      macros: pbd
      demonstrator.skill: 0.5,0.65,0.8,0.95
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.demonstrator.skill]
