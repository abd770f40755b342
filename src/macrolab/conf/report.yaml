# macrolab-report: the comparison table from the MLflow runs of one experiment.
#   macrolab-report                                   # the latest multirun of "quickstart"
#   macrolab-report tracking.experiment=paper         # the paper experiment
#   macrolab-report multirun=all group_by=[arm,params.k]
defaults:
  - paths: default
  - tracking: sqlite
  - _self_

# Which runs: "latest" (the most recent multirun of the experiment), "all", or a sweep folder.
multirun: latest
# Extra MLflow search filter, e.g. "params.k = '40'" or "tags.learner = 'q_learning'".
filter: ""
# Group runs by tags (arm, seed, selector, distance, learner, simulator) or params.<dotted key>.
group_by: [arm]
# The comparison: treatment against baseline (values of the first group_by key).
baseline: human
treatment: pbd
# Where the comparison figure, report.txt and report.json go.
output_dir: ${paths.outputs_dir}/reports/${tracking.experiment}
# Draw Fig. 5 curves from the per-episode metrics beside the comparison.
curves: true
# Print the paper's claims, each measured with an interval, a p-value and a verdict
# (docs/experiment.md, "The paper's claims"); reads every run's training curves.
claims: true

hydra:
  output_subdir: null
  run:
    dir: ${output_dir}
  job:
    name: report
    chdir: false
