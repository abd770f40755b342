# Every change of any movement starts a new primitive; nothing rounded, nothing merged.
quantisation: none
tolerance: 0.0
min_duration_ms: 0
max_duration_ms: null
