# States = nearest of n_states k-means centroids over these observation features (plugin
# macrolab-tslib), fitted like discretiser=quantile. Use: macrolab-train discretiser=kmeans_vq
name: kmeans_vq
features: [progress_m, lateral_m, heading_error_rad, speed_mps]
n_states: 64
seed: 0
iterations: 50
demonstrations: null  # fit on this demo file; null = on rollouts of the random-macro policy
fit_episodes: 50
