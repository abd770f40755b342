# @package _global_
# Exploration sweep: epsilon-greedy on every decision (the default) against one explored state
# per episode, both arms (docs/execution.md, "Learners"; measurements in docs/experiment.md,
# "Can the PbD agent beat the demonstrator?"). UCB1 is not swept here: it is one override,
# `learner.ucb_c=3 learner.epsilon_start=0`.
#   macrolab sweep=exploration   |   macrolab experiment=paper sweep=exploration
tracking:
  experiment: sweep-exploration
hydra:
  sweeper:
    params:
      macros: human_table1,pbd
      learner.exploration: epsilon_greedy,one_state_per_episode
      learner.epsilon_start: 0.2,0.4
      seed: 0,1,2
  callbacks:
    macrolab_tracking:
      group_by: [arm, params.learner.exploration, params.learner.epsilon_start]
