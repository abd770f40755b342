# Macros learnt from the demonstrations (PbD): every candidate span of consecutive primitives
# within one race up to eps_duration_ms (Eq. 2), then k representatives chosen by the
# `selector` over the `distance` (the paper: 40 macros, maximin, diff).
arm: pbd
source: generate
k: ${k}
eps_duration_ms: ${eps_duration_ms}
# How movements are scaled for the distance only (the macros keep the demonstrated values):
# demonstrated_range divides each movement by the largest magnitude the demonstration used, so
# the wheel counts as much as the pedals, as on the paper's device whose full wheel range its
# driver used. With `none` (literal normalised units) the scripted driver's small wheel inputs
# (|steer| <= 0.16) are swamped by the pedals: Maximin then picks 40 macros that barely steer,
# and no sequence of them gets round t1 (checked by an exhaustive beam search, docs/experiment.md).
movement_scale: demonstrated_range
