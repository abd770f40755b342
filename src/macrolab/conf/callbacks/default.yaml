# Training callbacks (docs/execution.md, "Callbacks"): each entry builds one registered
# component of kind `callback` (`macrolab-components --kind callback`). Their settings stay in
# `training` (progress, eval_every, checkpoint_every, keep_checkpoint). They run in the order
# their classes give (progress, evaluation, checkpoint, yours, MLflow, interrupt), not this one.
#   callbacks.progress=null                          # no progress bar
#   +callbacks.mine='{name: my_callback, every: 10}'   # a plugin's callback
# MLflow logging is one too: the main job adds it when tracking is on (tracking=none: absent).
progress:
  name: progress
evaluation:
  name: evaluation
checkpoint:
  name: checkpoint
interrupt:
  name: interrupt
