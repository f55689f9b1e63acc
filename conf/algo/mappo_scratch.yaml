# The heuristic-free hierarchy's selector: MAPPO with no heuristic anywhere in the loop, over
# driving_herd_scratch (the paper's PPO preset in 1H1T, then APG in the herd under random committed
# choices; both records say heuristic_free). The default's set-based actor and critic, no warm start.
# Each herder holds a chosen target until it is inside the goal (algo.commit,
# shepherd/tasks/commitment.py): without it the set selector does not learn from scratch (0.5%
# success after 1.3M frames); with it, 99.9% after 1M. The shipped policy commits the same way when
# deployed. The whole recipe: VARIANT=heuristic_free bash benchmarks/default_pipeline.sh
defaults:
  - mappo
  - _self_
preset: scratch
scratch: true
warm_start: null
commit: true
driver: driving_herd_scratch
arch: set
set_dim: 32
set_heads: 2
set_layers: 1
set_hidden: [64]
set_critic_hidden: [64]
set_target_keys: mean
lr: 3.0e-4
entropy_coeff: 0.01
critic_warmup_iterations: 0
total_frames: 3022848
