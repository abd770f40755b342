# A person drives in a pygame window (macrolab.demonstrations.keyboard):
#   Left/Right or A/D steer, Up/W accelerator, Down/S brake, R restarts the race, Esc quits.
#   A gamepad's left stick steers and its triggers are the pedals.
# Every parameter and its default: the signature of KeyboardDemonstrator, with `feel`
# (ControlFeel: how keys become analogue inputs) and `gamepad` (GamepadAxes: SDL axis numbers)
# (the schema `schema/demonstrator/keyboard`).
defaults:
  - /schema/demonstrator/keyboard@_here_
  - _self_
