# The shipped hierarchy against the P2P heuristic (Auletta et al. 2022) and Lama & di Bernardo 2024,
# at the paper's N = 2, M = 5 (paper Sec. "Benchmarking", Fig. metrics_benchmark_comparison a-b).
order: 30
title: "Hierarchy vs P2P and Lama (N=2, M=5)"
paper_ref: "Sec. 5.1: both policies achieve 100% success; the learned one beats P2P on completion time and efficiency (p < 0.001)"
kind: evaluate
overrides: [level=selection]
controllers: [mappo, p2p, lama, mappo_scratch]   # the first is ours (controller= replaces it); each is compared with it, mappo_scratch (heuristic-free) with P2P too
seeds: [0]
episodes: {quick: 100, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final, path_length_gathering, cooperation_final, jumps]
paper:
  mappo: {success_rate: 1.0}
  p2p: {success_rate: 1.0}
claims:
  - {metric: settling_time, better: lower, than: p2p}
  - {metric: path_length_final, better: lower, than: p2p}
