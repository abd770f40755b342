# @package _global_
# eps_Macro-Action sweep: how many PbD macros (K), human-defined as the reference.
#   macrolab sweep=k                      # quick training (the main job's defaults)
#   macrolab experiment=paper sweep=k     # 8,000 episodes per job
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
