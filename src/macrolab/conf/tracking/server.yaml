# MLflow at a tracking server (for a team or a cluster), e.g. a PostgreSQL-backed
#   mlflow server --backend-store-uri postgresql://user@db/mlflow --artifacts-destination s3://bucket/mlflow
# Every job (joblib, submitit/SLURM, ray) logs there; nothing is created locally.
enabled: true
uri: ${oc.env:MLFLOW_TRACKING_URI,http://127.0.0.1:5000}
experiment: quickstart
# null = the server decides (its --artifacts-destination / --default-artifact-root).
artifact_root: null
# Film the final greedy evaluation (gymnasium RecordVideo, needs pip install -e ".[video]") and
# log the MP4 as the run's artifact video/.
video: false
# MLflow's system metrics (system/*: CPU, memory, disk, network every 10 s) in each run, when psutil
# is installed; no measurable cost (docs/experiment.md)
system_metrics: true
