# Any macro library file (JSON as written by macrolab-generate, or hand-written YAML):
#   macrolab macros=file macros.path=/abs/path/library.json macros.arm=mine
arm: file
source: file
path: ???
# How a library file on the paper's device scale (`units: device`) reads the wheel: device units
# from the centre (50) to full lock. null: macrolab.units (10, so Table 1's w=40/60 is full
# lock); 50: the pedals' scale (w=40/60 is +-0.2 of full lock). The paper gives the range its
# driver used (40-60), not the device's lock, so both readings fit its text.
device_wheel_lock: null
