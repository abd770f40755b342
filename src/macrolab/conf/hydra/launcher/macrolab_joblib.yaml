# Hydra's joblib launcher with macrolab's local defaults: two jobs at a time (one per core of
# a small machine; raise it with hydra.launcher.n_jobs=N). Workers are reused loky processes:
# a job keeps no global state, and each uses one numba thread (NUMBA_NUM_THREADS), so
# workers x threads never oversubscribe the cores.
defaults:
  - joblib

n_jobs: 2
backend: loky
prefer: processes
