# Finish the section as fast as possible without leaving the track (docs/execution.md):
#   r = -time_cost_per_s * dt + progress_per_m * d(progress)      every tick
#       - off_track_penalty                                        leaving the track
#       + finish_bonus                                             crossing the end
#       - unfinished_per_m * (metres short of the end)             an episode ending unfinished
# A finished run scores progress_per_m * L - time_cost_per_s * T: the return ranks finished runs
# by section time. time_cost_per_s / progress_per_m (10 m/s here) is the speed of a "ghost car":
# each tick pays the metres gained on it; keep it below what the macros drive (docs/execution.md:
# 2 /s learns faster runs with demonstration macros but never finishes with human_table1).
# off_track_penalty > time_cost_per_s x training.max_episode_s (150 > 1 x 60) makes every
# finish, however slow, beat every crash.
# Every parameter and its default: the signature of macrolab.execution.rewards.section_time
# (the schema `schema/reward/section_time`, made from it; `macrolab-components` lists them).
defaults:
  - /schema/reward/section_time@_here_
  - _self_
