# Any macro library file (JSON as written by macrolab-generate, or hand-written YAML):
#   macrolab macros=file macros.path=/abs/path/library.json macros.arm=mine
arm: file
source: file
path: ???
