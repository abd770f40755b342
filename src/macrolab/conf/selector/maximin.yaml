# The paper's Maximin selection (Eq. 5-7): b1 = the first candidate, then greedy farthest point.
name: maximin
progress: true   # a progress bar when selection takes longer than 2 s
