# macrolab-record: drive demonstrations (the Primitive Action Collector) and segment them.
#   macrolab-record                                   # you drive: keyboard / gamepad window
#   macrolab-record demonstrator=scripted             # the scripted human-like driver, headless
#   macrolab-record demonstrator=telemetry demonstrator.path=export.csv segmentation=telemetry
# Writes demo.csv.gz (tick logs), primitives.csv (for macrolab-generate input=...) and figures.
defaults:
  # the top-level keys and their types (macrolab.apps.schemas.RecordSchema)
  - schema/app/record@_here_
  - simulator: track_driving
  - demonstrator: keyboard
  - segmentation: default
  - _self_

seed: 0
# Folder for the files; null = this run's Hydra output folder.
output: null
# Keep races of an earlier matching demo.csv.gz in the folder and drive only the missing ones.
resume: true
# Fig. 3 style traces of race 0 and the summary figure.
figures: true
# eps_Duration used for the candidate count in the summary (macrolab-generate's default).
eps_duration_ms: 1500

hydra:
  # with output= each run keeps its config in <output>/.hydra/<date>_<time>/
  output_subdir: ${macrolab.if_given:${output},.hydra/${now:%Y-%m-%d_%H-%M-%S},.hydra}
  run:
    dir: ${macrolab.if_given:${output},${output},outputs/record/${now:%Y-%m-%d}/${now:%H-%M-%S}}
  sweep:
    dir: outputs/record-multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: record
    chdir: false
