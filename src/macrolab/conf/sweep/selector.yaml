# @package _global_
# Selector sweep: the paper's Maximin against k-medoids and a random baseline (PbD arm).
#   macrolab sweep=selector   |   macrolab experiment=paper sweep=selector
tracking:
  experiment: sweep-selector
hydra:
  sweeper:
    params:
      macros: pbd
      selector: maximin,kmedoids,random
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, selector]
