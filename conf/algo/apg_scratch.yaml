# The scratch hierarchy's driver (issue 13): APG inside the herd with no heuristic in the loop.
# It starts from the from-scratch 1H1T PPO driver (driving_ppo) and, while it trains, each herder
# drives a target drawn uniformly at random that it holds until that target is inside the goal
# (algo.chooser=random, shepherd/tasks/commitment.py). Validation uses the same random chooser.
defaults:
  - apg
  - _self_
preset: scratch
scratch: true
init_actor: driving_ppo
chooser: random
