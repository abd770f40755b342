# Macros learnt from the demonstrations (PbD): every candidate span of consecutive primitives
# within one race up to eps_duration_ms (Eq. 2), then k representatives chosen by the
# `selector` over the `distance` (the paper: 40 macros, maximin, diff).
arm: pbd
source: generate
k: ${k}
eps_duration_ms: ${eps_duration_ms}
# How movements are scaled for the distance only (the macros keep the demonstrated values):
# demonstrated_range divides each movement by the largest magnitude the demonstration used, so
# the wheel spans -1..1 and a pedal 0..1: the wheel weighs twice a pedal's span. That is our
# rescaling, not the paper's: on the paper's device scale (`device`: wheel 40..60, pedals
# 50..100) the wheel weighs 0.4 of a pedal's span. With `none` (normalised units) the scripted
# driver's small wheel inputs (|steer| <= 0.16) are swamped by the pedals and Maximin picks
# macros that barely steer; with `device` over all 10 races the learner of experiment=paper
# finishes no run (docs/experiment.md, "Deviations from the paper").
movement_scale: demonstrated_range
# Candidates from the first this many races of the demonstration (null: every race). The paper
# drew its 2,034 candidates from one race; experiment=paper uses all 10 (about 27,000).
candidate_races: null
