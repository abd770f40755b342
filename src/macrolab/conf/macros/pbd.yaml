# Macros learnt from the demonstrations (PbD): every candidate span of consecutive primitives
# within one race up to eps_duration_ms (Eq. 2), then k representatives chosen by the
# `selector` over the `distance` (the paper: 40 macros, maximin, diff).
arm: pbd
source: generate
k: ${k}
eps_duration_ms: ${eps_duration_ms}
