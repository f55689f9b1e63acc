# The paper's robustness analysis: sigma, zeta and beta drawn per episode at +-20% (conf/env/robust.yaml),
# on two evaluation seeds.
order: 50
title: "Robustness: sigma, zeta, beta at ±20% (N=2, M=5)"
paper_ref: "Sec. 5.1, Fig. metrics_benchmark_comparison c-d: 99.8% success for the learned policy, 98.7% for P2P; p < 0.001"
kind: evaluate
overrides: [level=selection, env=robust]
controllers: [mappo, p2p, mappo_scratch]   # mappo_scratch: the heuristic-free hierarchy beside the default
seeds: [0, 1]
episodes: {quick: 100, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final, path_length_gathering]
paper:
  mappo: {success_rate: 0.998}
  p2p: {success_rate: 0.987}
claims:
  - {metric: settling_time, better: lower, than: p2p}
  - {metric: path_length_final, better: lower, than: p2p}
