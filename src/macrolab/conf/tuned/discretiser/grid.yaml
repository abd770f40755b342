# The main job's values for discretiser=grid: config.yaml picks tuned/<kind>/<choice> when
# it exists, so any other discretiser, a plugin's too, keeps its own defaults.
# The state grid as 4 offset copies (tile coding; docs/experiment.md, "How much is the training
# stream?"): the plain grid aliases 0 and 10 m/s at the start, and what one cell learns is lost
# on its neighbours. Over 3 training streams x 10 seeds, 4 tilings took the PbD arm from 16.06 s
# (27 of 30 runs finished) to 15.67 s (30 of 30); the human-defined arm, already near what its
# macros allow, stayed at 17.3 s. `discretiser.tilings=1` is the paper's plain Q-table.
tilings: 4
