# @package _global_
# The comparison on several tracks (issue 16): both arms x 10 seeds on each track of the list,
# each on that track's own default section (its file's `default`, else the start line through its
# first corner and 60 m beyond: docs/tracks.md), with state bins scaled to the track
# (conf/discretiser/grid.yaml) and the scripted demonstrator's 10 races x 2 laps of that track.
#   macrolab experiment=tracks                                   # the list below
#   macrolab experiment=tracks simulator.track=aalborg,e-track-2   # another list
# One table per track and a summary across tracks (macrolab.experiment.tracks).
# The list: E-Track 5 (the track every choice of this project was tuned on), alpine-2 (the one
# other track the learner's budget below was chosen on) and three TORCS road tracks that
# nothing was tuned on (held out): g-track-2, corkscrew and g-track-1 (docs/tracks.md has the
# scripted driver's discards on each). Seeds 10-19: no choice saw them (the tuning used seeds
# 0-2: conf/tune/*, alpine-2's budget below), as experiment=paper reports on seeds 10-29
# (docs/experiment.md). 100 runs: 21 min wall here (2 shared cores, load average 5 to 10;
# docs/tracks.md). TORCS's tracks by name need torcs-data.
defaults:
  - override /simulator: track_driving
  - override /demonstrator: scripted

description: "Human-defined vs PbD macros on several tracks (each on its own default section)"

tracking:
  experiment: tracks

simulator:
  track: e_track_5
  section: default
  start_m: 0.0
  end_m: null
  start_speed_mps: 0.0

demonstrator:
  races: 10
  laps: 2

# The learner's budget, the same for both arms and every track: 12,000 episodes with epsilon
# 0.2 -> 0 over 9,000 (the main job: 8,000 over 6,000). Monte Carlo pushes its frontier along the
# section a stretch at a time; on alpine-2's 631 m section (E-Track 5's is 390 m) exploration
# ended at 6,000 episodes with the frontier short of the end (human-defined seeds 0 and 2 never
# finished a training episode). Chosen on E-Track 5 and alpine-2, seeds 0-2 (docs/tracks.md);
# on seeds 10-19 alpine-2's human-defined arm still finishes only 1 of 10 (not re-tuned).
training:
  episodes: 12000
learner:
  epsilon_decay_episodes: 9000

# reward.timeout_penalty (running out of time costs like leaving the track) stays 0, as in the
# main job: 25 (= off_track_penalty) was tried on the tuning tracks and rejected there, since
# alpine-2's human-defined seed 0 then never finished (24.714 s without it; docs/tracks.md).

evaluation:
  beam_search:
    enabled: false   # its ghost paces (20-30 m/s) are E-Track 5's; off here (and it saves time)

hydra:
  sweeper:
    params:
      simulator.track: e_track_5,g-track-2,corkscrew,alpine-2,g-track-1
      macros: human_table1,pbd
      seed: range(10,20)
  sweep:
    subdir: ${hydra.job.num}_${simulator.track}_${arm}_seed${seed}
  callbacks:
    macrolab_tracking:
      _target_: macrolab.experiment.tracks.TracksCallback
      report: true
      group_by: [arm]
