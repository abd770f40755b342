# Training schedule (macrolab.execution.training.TrainingSettings).
episodes: 8000          # learning episodes (the paper: 8,000)
eval_every: 500         # greedy evaluation (epsilon 0) every this many episodes, and at the end
checkpoint_every: 500   # checkpoint.npz every this many episodes, at the end, and on Ctrl-C
max_episode_s: 60.0     # simulated time limit of one episode (cuts the running macro)
path: auto              # auto: compiled (numba) when the parts allow it, else generic | compiled | generic
progress: true          # progress bar
resume: null            # a checkpoint.npz to continue from (same config and seed)
block_episodes: 100     # episodes per call into the compiled loop (Ctrl-C is noticed between)
guide_share: 0.0        # share of episodes that drive the guide, a searched policy-consistent macro sequence (0: the paper's exploration; docs/experiment.md)
keep_checkpoint: false  # keep checkpoint.npz after a run that finished (to continue it with more episodes; an interrupted run keeps it always)
