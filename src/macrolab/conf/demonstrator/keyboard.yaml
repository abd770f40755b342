# A person drives in a pygame window (macrolab.demonstrations.keyboard):
#   Left/Right or A/D steer, Up/W accelerator, Down/S brake, R restarts the race, Esc quits.
#   A gamepad's left stick steers and its triggers are the pedals.
name: keyboard
races: 10
laps: 2
realtime: true          # one 20 ms tick per frame at 50 frames/s
wait_for_input: true    # the clock starts with the first press
window_px: [1100, 720]
pixels_per_m: 4.0       # zoom of the view around the car
feel:                   # how keys become analogue inputs (normalised units per second)
  steer_rate_per_s: 3.0     # towards full lock while held
  centre_rate_per_s: 5.0    # back to centre when released
  speed_sensitivity: 2.0    # less lock at speed: 1 / (1 + k (v / 30 m/s)^2), a third at 30 m/s
  pedal_rise_per_s: 4.0     # a pedal reaches full in 0.25 s
  pedal_fall_per_s: 8.0
  stick_dead_zone: 0.08
  stick_expo: 0.5
gamepad:                # SDL axis numbers (XInput pads: left stick 0, triggers 4 and 5)
  steer_axis: 0
  accel_axis: 5
  brake_axis: 4
  trigger_rest: -1.0    # the value a released trigger reads
