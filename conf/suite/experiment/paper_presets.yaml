# The paper's training recipes as shipped (algo=mappo_paper, dqn_ps_paper: from scratch over the 1H1T driver),
# against P2P; the paper's values are what its own trained policies reached.
order: 41
title: "Paper presets: mappo_paper and dqn_ps_paper (N=2, M=5)"
paper_ref: "Sec. 5.1: the paper's MAPPO policy reaches 100% success"
kind: evaluate
overrides: [level=selection]
controllers: [mappo_paper, dqn_ps_paper, p2p]
seeds: [0]
episodes: {quick: 30, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final, jumps]
replaceable: false
paper:
  mappo_paper: {success_rate: 1.0}
