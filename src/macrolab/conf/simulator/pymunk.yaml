# A pymunk rigid-body car on a track whose edges are static walls (macrolab.simulators.pymunk_car;
# docs/simulators_pymunk_highway.md). Touching a wall is the failure: pymunk solves the contact
# (it costs speed), info["off_track"] reports it, and it ends the episode unless
# terminate_off_track is false. One env.step() is one 20 ms tick of car.substeps pymunk steps.
# Every parameter and its default: the signature of PymunkCarEnv, the noise keys, and
# simulator.car's PymunkCarParameters (the schema `schema/simulator/pymunk`, made from them).
defaults:
  - /schema/simulator/pymunk@_here_
  - _self_
