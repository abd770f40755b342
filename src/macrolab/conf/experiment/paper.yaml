# @package _global_
# The paper's comparison (Sung & Cho, Section 4) with the ADAPTED method, as one Hydra multirun:
#   macrolab experiment=paper
# Adapted, not the paper as written (that is experiment=paper_literal): Diff on movements scaled
# by the range the driver used, candidates from all 10 races (the paper: one), gamma 0.99, a
# progress reward, epsilon-greedy exploration (docs/experiment.md lists each deviation, why, the
# setting that turns it off and its measured effect).
# The setting is experiment=paper_untuned (E-Track 5; 10 demonstration races x 2 laps by the
# scripted driver; PbD = 40 macros by Maximin over Diff; human-defined = the 40 macros
# reconstructed from Table 1; 8,000 Monte Carlo episodes on the start line to 390 m; both arms x
# seeds 0-9 = 20 jobs) with the shared setting the equal tuning budget picked for both arms
# (conf/tune/shared.yaml: epsilon 0.4 -> 0, off-track penalty 50, one grid; docs/experiment.md,
# "Equal tuning budget"). Each arm's own tuned setting:
#   macrolab experiment=paper_untuned +tune=own_human macros=human_table1
#   macrolab experiment=paper_untuned +tune=own_pbd macros=pbd
# Bigger: macrolab experiment=paper 'seed=range(0,30)' hydra.launcher.n_jobs=8
defaults:
  - paper_untuned
  - /tune/shared
  - _self_

description: "Sung & Cho's comparison, tuned equally for both arms: 40 human-defined vs 40 PbD macros (maximin, diff), 8,000 MC episodes, E-Track 5"

tracking:
  experiment: paper
