# No MLflow: results stay in the job's folder only (no report at the end of a multirun).
enabled: false
uri: ""
experiment: quickstart
artifact_root: null
