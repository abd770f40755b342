# The scripted human-like driver (macrolab.demonstrations.scripted): headless demonstrations.
# Reaction delay, noisy quantised inputs held ~100 ms..1.5 s, accelerator and brake in
# alternation. `null` values follow from `skill` (0 = novice, 1 = expert); set them to override
# (DriverProfile.resolved gives each formula). Every parameter and its default: the signature of
# macrolab.demonstrations.demonstrators.ScriptedDemonstrator, whose driver defaults are
# DriverProfile's (the schema `schema/demonstrator/scripted`): the paper's 10 races of 2 laps.
defaults:
  - /schema/demonstrator/scripted@_here_
  - _self_
