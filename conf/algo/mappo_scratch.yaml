# The scratch hierarchy's selector: MAPPO with no heuristic anywhere in the loop, over
# driving_herd_scratch (the paper's PPO preset in 1H1T, then APG in the herd under random committed
# choices; both records say heuristic_free). No warm start. Each herder holds a chosen target until it
# is inside the goal (algo.commit, shepherd/tasks/commitment.py); the shipped policy commits the
# same way when deployed. What each setting bought: docs/selection.md, "From scratch".
defaults:
  - mappo
  - _self_
preset: scratch
scratch: true
warm_start: null
commit: true
driver: driving_herd_scratch
lr: 3.0e-4
entropy_coeff: 0.01
critic_warmup_iterations: 0
total_frames: 20000000
