# The driving level: one herder, one target (paper Sec. 4.1, Fig. driving validation): PPO against DQN.
order: 10
title: "Driving: PPO vs DQN (N=1, M=1)"
paper_ref: "Sec. 4.1: both policies achieved 100% success; PPO outperformed DQN on all evaluated metrics"
kind: evaluate
overrides: [level=driving]
controllers: [ppo, dqn]
seeds: [0]
episodes: {quick: 200, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final, path_length_gathering]
paper:
  ppo: {success_rate: 1.0}
  dqn: {success_rate: 1.0}
claims:
  - {metric: settling_time, better: lower, than: dqn}
  - {metric: path_length_final, better: lower, than: dqn}
