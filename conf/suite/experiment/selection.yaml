# The target-selection level over the shipped driver, N = 2, M = 5 (paper Sec. 4.2): MAPPO against DQN with
# parameter sharing.
order: 20
title: "Selection: MAPPO vs DQN-PS (N=2, M=5)"
paper_ref: "Sec. 4.2: MAPPO outperforms DQN in settling time, control efficiency and cooperation"
kind: evaluate
overrides: [level=selection]
controllers: [mappo, dqn_ps]
seeds: [0]
episodes: {quick: 100, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final, cooperation_final]
claims:
  - {metric: settling_time, better: lower, than: dqn_ps}
  - {metric: path_length_final, better: lower, than: dqn_ps}
  - {metric: cooperation_final, better: higher, than: dqn_ps}
