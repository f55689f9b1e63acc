# The scratch hierarchy's driver: APG inside the herd with no heuristic in the loop.
# It starts from the 1H1T driver of the paper's PPO preset (driving_ppo_paper, trained from scratch)
# and, while it trains, each herder drives a target drawn uniformly at random that it holds until
# that target is inside the goal (algo.chooser=random, shepherd/tasks/commitment.py). Validation
# uses the same random chooser. The shipped driving_herd_scratch:
# python train.py level=herd_driving algo=apg_scratch env=training_herd seed=0 time_budget_s=600 validation.episodes=100
# (332 s; random committed choices over it 86.5%, P2P's choices 100% at t* 14.9 s: docs/selection.md)
defaults:
  - apg
  - _self_
preset: scratch
scratch: true
init_actor: driving_ppo_paper   # the paper PPO preset's 1H1T driver (heuristic-free); from driving_ppo every run got worse
chooser: random
