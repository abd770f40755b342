# No MLflow: results stay in the job's folder only (no report at the end of a multirun).
enabled: false
uri: ""
experiment: quickstart
artifact_root: null
# Film the final greedy evaluation (gymnasium RecordVideo, needs pip install -e ".[video]") and
# log the MP4 as the run's artifact video/.
video: false
# MLflow's system metrics (system/*: CPU, memory, disk, network every 10 s) in each run, when psutil
# is installed; no measurable cost (docs/experiment.md)
system_metrics: true
