# An existing demonstration: a demo file (demo.csv / demo.csv.gz, tick logs) or a primitive CSV.
#   demonstrator=file demonstrator.path=outputs/record/.../demo.csv.gz
defaults:
  - /schema/demonstrator/file@_here_
  - _self_
