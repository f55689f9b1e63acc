# Cohesive targets (Vaughan et al.'s flock term, docs/cohesive.md) against the model-based Pierson & Schwager
# controller and P2P; the hierarchy is not retrained.
order: 60
title: "Cohesive targets: hierarchy vs Pierson–Schwager (N=2, M=5)"
paper_ref: "Sec. 5.1: P&S 96.8% success, t_g 28.01 ± 23.67 s; ours 99.8%, 11.85 ± 6.87 s"
kind: evaluate
overrides: [level=selection, env.targets.model=cohesive]
controllers: [mappo, pierson_schwager, p2p, mappo_scratch]
seeds: [0]
episodes: {quick: 100, paper: 1000}
metrics: [gathering_time, settling_time, path_length_final]
paper:
  mappo: {success_rate: 0.998, "gathering_time:mean": 11.85}
  pierson_schwager: {success_rate: 0.968, "gathering_time:mean": 28.01}
claims:
  - {metric: gathering_time, better: lower, than: pierson_schwager}
