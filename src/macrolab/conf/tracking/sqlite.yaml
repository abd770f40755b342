# MLflow, embedded: one SQLite database shared by every job, at an absolute path.
# The database and the experiment are created once before parallel jobs start (Hydra callback
# macrolab.experiment.callbacks.TrackingCallback), so a fresh database is never raced.
# Review: mlflow ui --backend-store-uri sqlite:///<absolute path of outputs/mlflow.db>
# Every key, its type and default: macrolab.apps.schemas.TrackingSchema.
defaults:
  - /schema/settings/tracking@_here_
  - _self_
uri: sqlite:///${paths.outputs_dir}/mlflow.db
