# K distinct candidates uniformly at random (from seed): the baseline.
name: random
