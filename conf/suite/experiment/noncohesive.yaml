# The paper's non-cohesive targets against Pierson & Schwager, which relies on cohesion.
order: 61
title: "Non-cohesive targets: hierarchy vs Pierson–Schwager (N=2, M=5)"
paper_ref: "Sec. 5.1: P&S fails in the non-cohesive setup, 8.7% success"
kind: evaluate
overrides: [level=selection]
controllers: [mappo, pierson_schwager, p2p]
seeds: [0]
episodes: {quick: 30, paper: 1000}
metrics: [gathering_time, settling_time, path_length_final]
paper:
  pierson_schwager: {success_rate: 0.087}
