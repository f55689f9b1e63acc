# The scratch hierarchy's driver by PPO inside the herd: no heuristic in the loop.
# It fine-tunes the from-scratch 1H1T driver (driving_ppo) at level=herd_driving, where each herder
# drives a target drawn uniformly at random and held until that target is inside the goal
# (algo.chooser=random, shepherd/tasks/commitment.py); validation uses the same random chooser.
# The reward pays progress on the chosen target (k_p, tasks/rewards.py) instead of the paper's
# level terms k_a and k_s: under commitment those would charge every delivery with the next target's
# distance, so a herder would learn to park its target just outside the goal. k_t keeps the team's
# excess distance (every target, delivered or not) in every herder's reward.
# python train.py level=herd_driving algo=ppo_herd_scratch env=training_herd
# Measured: 32.5-37.5% success under random committed choices over 8M frames, a plateau
# (driving_ppo: 27.5%, driving_herd: 94.5%); docs/selection.md, "What did not work".
defaults:
  - ppo
  - _self_
preset: scratch
scratch: true
init_actor: driving_ppo
chooser: random
lr: 1.0e-4
log_std_init: 0.0
entropy_coeff: 0.0
max_grad_norm: 1.0
critic_warmup_iterations: 10
total_frames: 20000000
validate_every_frames: 2000000
reward: {k_a: 0.0, k_s: 0.0, k_c: 0.001, k_h: 5.0, k_t: 0.01, k_p: 1.0}
