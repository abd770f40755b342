# macrolab: the main job. Sung & Cho's comparison end to end, per job:
#   demonstrate (scripted driver) -> generate macros (PbD arm) -> train -> evaluate -> MLflow.
#
# `macrolab` with these defaults is a quicker but faithful version of `experiment=paper`: both
# arms (human-defined and PbD macros) x 5 seeds (the paper experiment runs 10) x 8,000 episodes
# as one Hydra multirun on the joblib launcher (about 1.5 minutes on 2 cores the first time,
# 1 once numba has compiled: benchmarks/bench_main.py --main-job); it ends by printing the
# report (macrolab-report).
# Fewer episodes are not faithful: at 3,000-5,000 episodes the PbD agent has not yet overtaken
# the human-defined one (docs/experiment.md). Examples:
#   macrolab                                          # the quickstart comparison (< 2 min)
#   macrolab experiment=paper                         # the paper: 2 arms x 10 seeds x 8,000 episodes
#   macrolab macros=pbd seed=3 hydra.mode=RUN         # one job, no sweep
#   macrolab experiment=paper sweep=k                 # eps_Macro-Action sweep (conf/sweep/)
#   macrolab macros=file macros.path=my_library.json macros.arm=mine
defaults:
  # the main job's top-level keys and their types (macrolab.apps.schemas.MainSchema)
  - schema/app/main@_here_
  - paths: default
  - tracking: sqlite
  - simulator: track_driving
  - demonstrator: scripted
  - segmentation: default
  - distance: diff
  - selector: maximin
  - discretiser: grid
  - reward: progress
  - learner: monte_carlo
  - training: default
  - callbacks: default
  - macros: pbd
  # The main job's values for the built-in reward, discretiser and learner it uses (the
  # progress reward with penalty 25, 4 tilings, gamma 0.99: why, in each file). A choice
  # without a file there, such as a plugin's, keeps its own defaults.
  - optional tuned/reward@reward: ${reward}
  - optional tuned/discretiser@discretiser: ${discretiser}
  - optional tuned/learner@learner: ${learner}
  - _self_
  - experiment: null
  - sweep: null
  - override hydra/launcher: macrolab_joblib

description: "Quickstart: human-defined vs PbD macros on E-Track 5 (quick version of experiment=paper)"

# The training run's seed (learning and evaluation draws; the selector's generator).
seed: 0
# The demonstration's seed: one demonstration for every job, as one person drove for the paper.
demo_seed: 0
# eps_Macro-Action: how many macros the PbD arm selects (the paper: 40).
k: 40
# eps_Duration: the longest macro candidate in ms.
eps_duration_ms: 1500
# The arm this job belongs to (a tag in MLflow): human | pbd | whatever macros.arm says.
arm: ${macros.arm}

# The section: the track's own `default` section, from a standing start on the start line (as a
# TORCS race). On E-Track 5 that is 0 -> 390 m, through s1 and the whole first left turn t1 into
# the right turn t2, which the scripted demonstrator drives in about 15 s, like the paper's 15 s
# section (conf/tracks/e_track_5.yaml, docs/experiment.md); on a track whose file names no
# default it is computed: the start line through the first corner and 60 m beyond
# (docs/tracks.md). An explicit simulator.end_m=<m> replaces it.
simulator:
  section: default
  start_m: 0.0
  end_m: null
  start_speed_mps: 0.0

training:
  episodes: 8000
  eval_every: 500
  checkpoint_every: 1000
  progress: false

evaluation:
  # Steering reversals count sign changes of the wheel beyond +-zigzag_deadband (normalised;
  # 0.05 = half a unit of the paper's 40..60 device scale); fig6_zoom zooms Fig. 6 to the
  # section (false: the whole track). Defaults: macrolab.apps.schemas.EvaluationSchema.
  # What the macros allow, apart from learning: searches over macro sequences find the fastest
  # finish they can (macros/beam_section_time_s; built-in simulator only, about 10 s once per
  # library: cached under paths.cache_dir). The beam (beam_search.width, default 40) ranks
  # states by metres gained on a ghost car, and one pace can prune every state that would
  # finish, so it runs each pace in beam_search.ghost_mps (default [20, 25, 30]); the cell
  # search keeps the earliest state per cell of beam_search.cell = [progress m, speed m/s,
  # lateral m] (default [8, 4, 4]; null: the beam only). The faster finish of the two is
  # reported.
  beam_search:
    enabled: true

hydra:
  mode: MULTIRUN
  job:
    name: macrolab
    chdir: false
    env_set:
      # numba threads x joblib workers must not oversubscribe the cores (the callback also
      # caps NUMBA_NUM_THREADS by the number of parallel jobs).
      OMP_NUM_THREADS: "1"
  run:
    dir: ${paths.outputs_dir}/runs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: ${paths.outputs_dir}/multirun/${tracking.experiment}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${arm}_seed${seed}
  sweeper:
    # seed first, so the arms alternate (#0 human seed 0, #1 pbd seed 0, ...): the two
    # workers' first jobs search two different libraries side by side, neither waits idle
    params:
      seed: range(0,5)
      macros: human_table1,pbd
  callbacks:
    macrolab_tracking:
      _target_: macrolab.experiment.callbacks.TrackingCallback
      report: true
      group_by: [arm]
    macrolab_interrupts:
      # Ctrl-C stops the sweep after every running job has saved its checkpoint (and prints
      # one resume line per job); workers die with the launcher (macrolab.experiment.interrupts)
      _target_: macrolab.experiment.interrupts.SweepInterruptCallback
