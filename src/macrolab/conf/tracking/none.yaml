# No MLflow: results stay in the job's folder only (no report at the end of a multirun).
# Every key, its type and default: macrolab.apps.schemas.TrackingSchema.
defaults:
  - /schema/settings/tracking@_here_
  - _self_
enabled: false
uri: ""
