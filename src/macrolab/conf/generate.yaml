# macrolab-generate: the Macro-Action Generation Stage (paper 3.2) on a primitive-action CSV.
#   macrolab-generate input=my_primitives.csv k=40 eps_duration_ms=1500 distance=dtw selector=kmedoids
defaults:
  # the top-level keys and their types (macrolab.apps.schemas.GenerateSchema)
  - schema/app/generate@_here_
  - distance: diff
  - selector: maximin
  # MLflow: off here (these apps write their files to their folder); tracking=sqlite
  # records the run too, in the experiment below, beside the main job's database
  - tracking: none
  - _self_

# The primitive-action CSV; null = the bundled example: one race of the scripted driver on
# the built-in simulator (macrolab/data/examples/e_track_5_scripted_race.csv).
input: null
# The movement columns of the CSV (another simulator's movements: list them here).
movement_names: [steer, accel, brake]
# Where the library and figure go; null = this run's Hydra output folder.
output: null
# eps_Macro-Action: how many macros to select.
k: 40
# eps_Duration: the longest candidate, in ms (the paper's 2,034 candidates from one race).
eps_duration_ms: 1500
seed: 0
# Scale movements for the distance only: none (normalised units) | device (the paper's device
# units: wheel 40..60 over full lock, pedals 50..100) | demonstrated_range (each movement divided
# by the largest magnitude demonstrated, so small wheel inputs count twice a pedal's span; ours,
# not the paper's) | demonstrated_std | {steer: 0.16, ...}. Macros keep the demonstrated values.
movement_scale: none
# Library file name and figure file name inside the output folder (figure: null = none).
library_file: macro_library.json
figure_file: macros.png
# How many macros the figure shows (the paper's Fig. 4 shows 16 of 40); null = all.
figure_max_macros: null

hydra:
  # with output= each run keeps its config in <output>/.hydra/<date>_<time>/
  output_subdir: ${macrolab.if_given:${output},.hydra/${now:%Y-%m-%d_%H-%M-%S},.hydra}
  run:
    dir: ${macrolab.if_given:${output},${output},outputs/generate/${now:%Y-%m-%d}/${now:%H-%M-%S}}
  sweep:
    dir: outputs/generate-multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: generate
    chdir: false
  help:
    app_name: macrolab-generate
    header: |
      macrolab-generate: the Macro-Action Generation Stage (Sung & Cho, section 3.2).
      A primitive-action CSV in; candidates (Eq. 2), K macros chosen by a selector over a
      distance (Maximin over Diff, Eq. 4-7, by default); out a macro library file, a Fig. 4
      figure and a summary.

        macrolab-generate input=primitives.csv k=40 eps_duration_ms=1500
        macrolab-generate distance=dtw selector=kmedoids seed=3 output=libraries/dtw
        macrolab-generate -m selector=maximin,kmedoids,random
    footer: |
      Documentation: docs/generation.md (file formats, distances, selectors, plugins).
      Components (with plugins): macrolab-components --kind distance | selector
    template: |
      ${hydra.help.header}
      == Choices (group=option) ==
      distance: diff, dtw, or a plugin's;  selector: maximin, kmedoids, random, or a plugin's

      == This config (override any key: key=value) ==
      $CONFIG
      ${hydra.help.footer}

# tracking=sqlite: the main job's database (outputs/mlflow.db in the folder you run in, or under
# MACROLAB_ROOT), experiment "generate"
paths:
  outputs_dir: ${oc.env:MACROLAB_ROOT,${macrolab.cwd:}}/outputs
tracking:
  experiment: generate
