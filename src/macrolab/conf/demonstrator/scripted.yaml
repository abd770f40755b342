# The scripted human-like driver (macrolab.demonstrations.scripted): headless demonstrations.
# Reaction delay, noisy quantised inputs held ~100 ms..1.5 s, accelerator and brake in
# alternation. `null` values follow from `skill` (0 = novice, 1 = expert); set them to override.
name: scripted
races: 10               # the paper: 10 races ...
laps: 2                 # ... of 2 laps of E-Track 5
skill: 0.8
reaction_ms: null       # from skill: 260 - 120 * skill (164 ms at 0.8)
hold_median_ms: null    # median hold between changes of the wheel or of the pedals: 520 - 180 * skill
hold_min_ms: 100
hold_max_ms: 1500
steer_noise: null       # sd of the wheel noise before rounding: 0.008 + 0.02 * (1 - skill)
pedal_noise: null       # sd of the pedal noise: 0.04 + 0.12 * (1 - skill)
speed_noise_mps: null   # how much it misjudges its speed at each decision: 0.6 + 1.5 * (1 - skill)
steer_step: 0.02        # wheel steps (0.02 = 0.2 units of the paper's device scale, 40..60)
pedal_step: 0.1         # pedal steps (0.1 = five device units)
corner_grip: null       # share of the tyres' grip used in bends: 0.70 + 0.15 * skill
brake_grip: null        # share of the grip used to brake: 0.55 + 0.25 * skill
line_width: null        # share of the usable half-width the racing line uses: 0.45 + 0.35 * skill
limit_grip: null        # its limit: past the speed this share of grip allows in the bend ahead ...
limit_brake: null       # ... or braking at this share, it brakes hard at once: 0.9 + 0.25 * skill,
                        # 0.5 + 0.5 * skill (never reached on E-Track 5 at the default skill)
edge_margin_m: 2.5      # the line keeps this far from the edge
lookahead_s: 0.9        # the driver looks this far ahead (seconds at the current speed)
max_attempts: 5         # a race that ends off the track is driven again (as a person restarts)
max_race_s: 600
