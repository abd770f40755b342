# macrolab-train: the Macro-Action Execution Stage (paper 3.3) from a macro library file.
#   macrolab-train library=outputs/generate/.../macro_library.json
#   macrolab-train library=pkg://macrolab.conf/macro_libraries/human_table1.yaml learner=q_learning
#   macrolab-train library=lib.json training.episodes=2000 training.resume=path/to/checkpoint.npz
# The same components and tuned values as the main job (config.yaml), so a library trained
# here learns as it does in `macrolab` (tests/test_defaults.py checks the two agree). The
# section stays the simulator's own (a lap; highway_racetrack has no named sections): for the
# main job's task give simulator.section=default (E-Track 5: 0..390 m) or simulator.end_m=390.
defaults:
  # the top-level keys and their types (macrolab.apps.schemas.TrainSchema)
  - schema/app/train@_here_
  - simulator: track_driving
  - discretiser: grid
  - reward: progress
  - learner: monte_carlo
  - training: default
  - callbacks: default
  - optional tuned/reward@reward: ${reward}
  - optional tuned/discretiser@discretiser: ${discretiser}
  - optional tuned/learner@learner: ${learner}
  # MLflow: off here (these apps write their files to their folder); tracking=sqlite
  # records the run too, in the experiment below, beside the main job's database
  - tracking: none
  - _self_

# The macro library: a file written by macrolab-generate, a hand-written YAML library, or
# pkg://macrolab.conf/macro_libraries/<name>.yaml for one shipped with macrolab.
library: ???
seed: 0
# Where results go; null = this run's Hydra output folder.
output: null

hydra:
  # with output= each run keeps its config in <output>/.hydra/<date>_<time>/
  output_subdir: ${macrolab.if_given:${output},.hydra/${now:%Y-%m-%d_%H-%M-%S},.hydra}
  run:
    dir: ${macrolab.if_given:${output},${output},outputs/train/${now:%Y-%m-%d}/${now:%H-%M-%S}}
  sweep:
    dir: outputs/train-multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: train
    chdir: false

# tracking=sqlite: the main job's database (outputs/mlflow.db in the folder you run in, or under
# MACROLAB_ROOT), experiment "train"
paths:
  outputs_dir: ${oc.env:MACROLAB_ROOT,${macrolab.cwd:}}/outputs
tracking:
  experiment: train
