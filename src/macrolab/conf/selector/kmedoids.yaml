# k-medoids (FasterPAM, the kmedoids package) on the N x N float32 distance matrix.
name: kmedoids
max_iter: 100
init: random          # random (seeded from seed) | build | first
max_memory_gib: 24    # the matrix takes 4 N^2 bytes: 24 GiB allows N up to ~80,000
sample: false         # beyond that: false = refuse; true = run on a random sample that fits
progress: true    # a progress bar while the matrix takes longer than 2 s
n_cpu: 1              # FasterPAM threads: 1 = sequential (reproducible, parallel-job safe); -1 = all cores
method: auto          # exact = the full matrix; clara = FasterPAM on samples; auto = exact up to exact_max_n
exact_max_n: 25000    # the full matrix of 25,000 candidates: 2.5 GB, about 90 s here
clara_sample: 4000    # candidates per CLARA sample (64 MB matrix)
clara_draws: 5        # CLARA samples; the medoids with the lowest loss over all candidates win
