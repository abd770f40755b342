# The paper's 40 human-defined macros (28 accelerating, 12 decelerating), reconstructed from
# its Table 1 (see conf/macro_libraries/human_table1.yaml and docs/experiment.md).
arm: human
source: file
path: pkg://macrolab.conf/macro_libraries/human_table1.yaml
