# @package _global_
# The paper's experiment on TORCS 1.3.7 (plugin macrolab-torcs), sized to finish in a few
# hours on 2 cores:
#   macrolab experiment=paper_torcs
# What experiment=paper does (E-Track 5; the scripted driver demonstrates 10 races x 2 laps,
# here on TORCS; PbD = 40 macros by Maximin over Diff against the 40 human-defined ones of
# Table 1; Monte Carlo on the section from the start line to 390 m, standing start), with
# 4,000 episodes per run (the paper: 8,000) and 3 seeds per arm: 2 arms x 3 seeds = 6 jobs,
# 2 at a time, each with its own TORCS: 24,000 episodes. Measured on this shared 2-core machine
# (docs/torcs.md): about 8,900 episodes/h with 2 jobs, so about 2.5-3 h here, about 30 min on
# an idle machine (projected from measured per-job figures). Resumable: after Ctrl-C (or a
# kill) the same command continues every job from its checkpoint in
# outputs/multirun/paper_torcs/<job>/training/ (macrolab_torcs.resume). 4,000 episodes is NOT the paper's budget: on the built-in simulator the PbD
# arm overtakes the human-defined one only after 5,000 (docs/experiment.md), and on TORCS no
# episode of the first 1,000 finished the section; this config runs the paper's pipeline on
# TORCS and its learning curves, not the paper's end point. The full budget:
#   macrolab experiment=paper simulator=torcs      (docs/torcs.md has its measured wall time)
defaults:
  - override /simulator: torcs
  - override /demonstrator: scripted
  - override /distance: diff
  - override /selector: maximin
  - override /learner: monte_carlo

description: "Sung & Cho's comparison on TORCS 1.3.7: 40 human-defined vs 40 PbD macros, 4,000 MC episodes, E-Track 5"

tracking:
  experiment: paper_torcs

simulator:
  track: e_track_5
  section: default     # E-Track 5's: 0 -> 390 m (conf/tracks/e_track_5.yaml)
  start_m: 0.0
  end_m: null
  start_speed_mps: 0.0

demonstrator:
  races: 10
  laps: 2

k: 40
eps_duration_ms: 1500

learner:
  # the paper's schedule scaled to the shorter run: epsilon reaches its floor at 3/4 of it,
  # as experiment=paper's 6,000 of 8,000
  epsilon_decay_episodes: 3000

training:
  episodes: 4000
  eval_every: 500
  # resumable: the same command continues each job from its last checkpoint (Ctrl-C saves
  # one; a kill loses at most checkpoint_every episodes); a finished job keeps its checkpoint
  # so it is not trained again (macrolab_torcs.resume)
  checkpoint_every: 100
  keep_checkpoint: true
  resume: ${macrolab_torcs_checkpoint:${hydra:runtime.output_dir}}

evaluation:
  beam_search:
    enabled: false   # the macro-sequence searches run on the built-in simulator only

hydra:
  sweep:
    dir: ${paths.outputs_dir}/multirun/paper_torcs   # fixed: the same command finds its jobs
  callbacks:
    macrolab_torcs_continue:
      _target_: macrolab_torcs.resume.ContinueSweep
  sweeper:
    params:
      macros: human_table1,pbd
      seed: range(0,3)
