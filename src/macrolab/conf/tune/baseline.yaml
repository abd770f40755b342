# @package _global_
# Tuning trial (docs/experiment.md, "Equal tuning budget"): the settings as they are.
description: "tune baseline"
