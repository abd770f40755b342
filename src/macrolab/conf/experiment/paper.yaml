# @package _global_
# The paper's experiment (Sung & Cho, Section 4), as one Hydra multirun:
#   macrolab experiment=paper
# E-Track 5; 10 demonstration races x 2 laps by the scripted driver; PbD = 40 macros by Maximin
# over Diff; human-defined = the 40 macros reconstructed from Table 1; 8,000 Monte Carlo
# episodes on the section the demonstrator drives in about 15 s (start line to 390 m, standing
# start); both arms x 10 seeds = 20 jobs on the joblib launcher (2 at a time on 2 cores).
# Bigger: macrolab experiment=paper 'seed=range(0,30)' hydra.launcher.n_jobs=8
defaults:
  - override /simulator: track_driving
  - override /demonstrator: scripted
  - override /distance: diff
  - override /selector: maximin
  - override /learner: monte_carlo

description: "Sung & Cho's comparison: 40 human-defined vs 40 PbD macros (maximin, diff), 8,000 MC episodes, E-Track 5"

tracking:
  experiment: paper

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
  epsilon_decay_episodes: 6000

training:
  episodes: 8000
  eval_every: 500
  checkpoint_every: 1000

hydra:
  sweeper:
    params:
      macros: human_table1,pbd
      seed: range(0,10)
