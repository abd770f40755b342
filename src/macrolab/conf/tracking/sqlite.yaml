# MLflow, embedded: one SQLite database shared by every job, at an absolute path.
# The database and the experiment are created once before parallel jobs start (Hydra callback
# macrolab.experiment.callbacks.TrackingCallback), so a fresh database is never raced.
# Review: mlflow ui --backend-store-uri sqlite:///<absolute path of outputs/mlflow.db>
enabled: true
uri: sqlite:///${paths.outputs_dir}/mlflow.db
# One MLflow experiment per experiment config (experiment=paper sets "paper").
experiment: quickstart
# Where artifacts go; null = beside the database (outputs/mlartifacts).
artifact_root: null
# Film the final greedy evaluation (gymnasium RecordVideo, needs pip install -e ".[video]") and
# log the MP4 as the run's artifact video/.
video: false
# MLflow's system metrics (system/*: CPU, memory, disk, network every 10 s) in each run, when psutil
# is installed; no measurable cost (docs/experiment.md)
system_metrics: true
