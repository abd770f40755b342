# Where a job reads and writes. Hydra does not change the working directory (1.2+), so every
# job of a multirun (joblib workers, submitit jobs) sees the same root: the folder you ran from.
# Set MACROLAB_ROOT to put outputs elsewhere (e.g. a shared file system on a cluster).
# The keys and their types: macrolab.apps.schemas.PathsSchema.
defaults:
  - /schema/settings/paths@_here_
  - _self_
root_dir: ${oc.env:MACROLAB_ROOT,${hydra:runtime.cwd}}
# Everything macrolab writes: runs, multiruns, the MLflow database, caches.
outputs_dir: ${paths.root_dir}/outputs
# Demonstrations and generated libraries, keyed by the hash of the config that made them, so
# the jobs of a multirun (and later runs) record and generate them once.
cache_dir: ${paths.outputs_dir}/cache
# This job's own folder (Hydra's run or sweep sub-folder).
output_dir: ${hydra:runtime.output_dir}
