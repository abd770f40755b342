# The paper's 40 human-defined macros (28 accelerating, 12 decelerating), reconstructed from
# its Table 1 (see conf/macro_libraries/human_table1.yaml and docs/experiment.md).
arm: human
source: file
path: pkg://macrolab.conf/macro_libraries/human_table1.yaml
# How a library file on the paper's device scale (`units: device`) reads the wheel: device units
# from the centre (50) to full lock. null: macrolab.units (10, so Table 1's w=40/60 is full
# lock); 50: the pedals' scale (w=40/60 is +-0.2 of full lock). The paper gives the range its
# driver used (40-60), not the device's lock, so both readings fit its text.
device_wheel_lock: null
