# TORCS 1.3.7 in the loop (plugin macrolab-torcs): TORCS's car1-trb1 on TORCS's E-Track 5, one
# decision tick (20 or 22 ms of TORCS game time) per step, TORCS headless in results-only mode,
# driven in lockstep by the macrolab_scr robot (gymnasium id macrolab/Torcs-v0). Set up once
# with `macrolab-torcs setup` (as root). Keys as in track_driving where they mean the same;
# docs/torcs.md has the differences.
name: torcs
track: e_track_5              # macrolab's track: the section, the frame of x/y, the driver's map
torcs_track: null             # TORCS's track name; null = the macrolab name with dashes (e-track-5)
torcs_category: null          # null = found in TORCS's data (e-track-5 is in "oval")
torcs_car: car1-trb1          # the class the built-in car imitates
section: null
start_m: 0.0
end_m: null
laps: 1
start_speed_mps: 0.0          # TORCS's grid: standing start (only 0)
start_lateral_m: 0.0          # on the centreline (only 0)
off_track_margin_m: 0.0
terminate_off_track: true
max_time_s: null              # null = 30 s + 1 s per 5 m of section, of TORCS game time
lookahead_m: [25.0, 50.0, 100.0]
action_noise_std: {}
observation_noise_std: {}
start_noise_std: {}           # only {} (every episode starts on TORCS's grid)
render_mode: null             # results-only TORCS has no window
