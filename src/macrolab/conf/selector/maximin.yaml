# The paper's Maximin selection (Eq. 5-7): b1 = the first candidate, then greedy farthest point.
name: maximin
progress: false
