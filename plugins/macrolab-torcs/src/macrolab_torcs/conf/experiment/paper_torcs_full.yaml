# @package _global_
# The paper's full comparison on TORCS 1.3.7, resumable across sessions:
#   macrolab experiment=paper_torcs_full
# experiment=paper as it is (E-Track 5, 0 -> 390 m from a standing start; 10 demonstration races
# x 2 laps, here on TORCS; 40 human-defined vs 40 PbD macros; 8,000 Monte Carlo episodes with the
# shared tuned setting; both arms x seeds 0-9 = 20 jobs, 2 at a time, each with its own TORCS),
# with simulator=torcs and what makes it resumable, as experiment=paper_torcs: a fixed sweep
# folder, a checkpoint every 100 episodes, finished jobs kept. Ctrl-C, then the same command
# continues. Each job logs its wall time (time/total_s) and its CPU time with its TORCS's
# (time/cpu_s); docs/torcs.md has the measured totals.
defaults:
  - paper
  - override /simulator: torcs
  - _self_

description: "Sung & Cho's comparison on TORCS 1.3.7, as experiment=paper: 40 human-defined vs 40 PbD macros, 8,000 MC episodes, E-Track 5"

tracking:
  experiment: paper_torcs_full

training:
  checkpoint_every: 100
  keep_checkpoint: true
  resume: ${macrolab_torcs_checkpoint:${hydra:runtime.output_dir}}

evaluation:
  beam_search:
    enabled: false   # the macro-sequence searches run on the built-in simulator only

hydra:
  sweep:
    dir: ${paths.outputs_dir}/multirun/paper_torcs_full   # fixed: the same command finds its jobs
  callbacks:
    macrolab_torcs_continue:
      _target_: macrolab_torcs.resume.ContinueSweep
