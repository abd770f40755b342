# The paper's Diff (Eq. 4): Euclidean distance of the zero-padded tick series,
# computed exactly on the run-length form. No parameters.
name: diff
