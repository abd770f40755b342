# k-medoids (FasterPAM, the kmedoids package) on the N x N float32 distance matrix.
name: kmedoids
max_iter: 100
init: random          # random (seeded from seed) | build | first
max_memory_gib: 24    # the matrix takes 4 N^2 bytes: 24 GiB allows N up to ~80,000
sample: false         # beyond that: false = refuse; true = run on a random sample that fits
progress: true    # a progress bar while the matrix takes longer than 2 s
n_cpu: 1              # FasterPAM threads: 1 = sequential (reproducible, parallel-job safe); -1 = all cores
