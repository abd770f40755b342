# Training schedule. Every key, its type and default: macrolab.execution.training.TrainingSettings
# (its docstring says what each does; the schema `schema/settings/training` is made from it).
defaults:
  - /schema/settings/training@_here_
  - _self_
