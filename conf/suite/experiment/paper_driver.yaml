# The paper's PPO driving recipe (algo=ppo_paper) as shipped (driving_ppo_paper), against P2P's driving.
order: 40
title: "Paper preset: the PPO driver of algo=ppo_paper (N=1, M=1)"
paper_ref: "Sec. 4.1: the PPO driver reaches 100% success"
kind: evaluate
overrides: [level=driving, controller=ppo, controller.checkpoint=driving_ppo_paper]
controllers: [ppo, p2p]
seeds: [0]
episodes: {quick: 200, paper: 1000}
metrics: [settling_time, gathering_time, path_length_final]
replaceable: false
paper:
  ppo: {success_rate: 1.0}
