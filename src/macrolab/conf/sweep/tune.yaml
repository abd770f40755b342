# @package _global_
# The equal tuning budget (docs/experiment.md, "Equal tuning budget"): one plain Hydra grid of
# trial x arm x seed, the same 10 trials for both arms, tuning seeds 0-2 (of the tuning seeds 0-4; compute).
#   macrolab experiment=paper_untuned sweep=tune    # 60 jobs
#   python -m macrolab.experiment.tuning            # the objective per trial and arm, the picks
# A trial (conf/tune/<name>.yaml) changes one factor of the setting it runs on (one factor at a
# time): reward, gamma (2 levels), off-track penalty (2), tilings, exploration (2), the library
# reading (the human-defined library's device wheel; PbD's Diff units).
tracking:
  experiment: tune
hydra:
  sweeper:
    params:
      +tune: baseline,reward_time,gamma_098,gamma_1,penalty_10,penalty_50,tilings_1,epsilon_0,epsilon_04,library_alt
      macros: human_table1,pbd
      seed: range(0,3)
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.description]
