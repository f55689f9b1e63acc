# A goal moving along a sigmoid-like path (level=tracking; docs/notes/measurements.md, "Tracking").
order: 80
title: "Tracking a moving goal (N=2, M=5)"
paper_ref: "Sec. 5.3: the targets' mean stays within the moving goal region throughout"
kind: evaluate
overrides: [level=tracking]
controllers: [mappo, p2p, mappo_scratch]   # mappo_scratch: the heuristic-free hierarchy beside the default
seeds: [0]
episodes: {quick: 10, paper: 1000}
metrics: [tracked_rate, centroid_distance_mean, chi_after_gathering, gathering_time, path_length_final]
claims:
  - {metric: centroid_distance_mean, better: lower, than: p2p}
