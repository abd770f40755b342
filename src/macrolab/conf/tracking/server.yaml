# MLflow at a tracking server (for a team or a cluster), e.g. a PostgreSQL-backed
#   mlflow server --backend-store-uri postgresql://user@db/mlflow --artifacts-destination s3://bucket/mlflow
# Every job (joblib, submitit/SLURM, ray) logs there; nothing is created locally.
# Every key, its type and default: macrolab.apps.schemas.TrackingSchema.
defaults:
  - /schema/settings/tracking@_here_
  - _self_
enabled: true
uri: ${oc.env:MLFLOW_TRACKING_URI,http://127.0.0.1:5000}
