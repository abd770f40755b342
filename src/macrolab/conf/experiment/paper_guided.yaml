# @package _global_
# experiment=paper_untuned (the setting before the equal tuning budget, on which its figures were
# measured) with guided exploration (beyond the paper; docs/experiment.md, "Guided
# exploration"): 5% of the 8,000 training episodes, drawn at random, drive the guide, the
# fastest macro sequence a beam search finds that a policy over the learner's states can follow;
# the rest are the paper's epsilon-greedy Monte Carlo. Both arms are guided, each by a search in
# its own library. The guide comes from a model (the search copies simulator states), so this is
# no longer model-free learning.
#   macrolab experiment=paper_guided
defaults:
  - paper_untuned

description: "experiment=paper with guided exploration: 5% of episodes drive a searched, state-consistent macro sequence"

tracking:
  experiment: paper-guided

training:
  guide_share: 0.05
