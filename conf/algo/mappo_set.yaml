# The size-agnostic selector of the default hierarchy (controller=mappo, docs/scaling.md): the set-based actor
# and critic, one set of weights for any N herders and M targets. A P2P warm start over N=2, M=5 and
# five large-herd sizes and goal radii (rho_0 scaled with sqrt(M) as the scaling presets do, rho_G
# down to where neither controller holds every target), then MAPPO at N=2, M=5 over
# driving_herd_scratch. Every key here is what the shipped policy was trained with
# (shepherd/pretrained/selection_mappo_set.json spells them out; a test checks the two agree).
#   python train.py level=selection algo=mappo_set seed=0 validation.every_frames=163840 validation.workers=1
defaults:
  - mappo
  - _self_
arch: set
driver: driving_herd_scratch
set_dim: 32
set_heads: 2
set_layers: 1
set_hidden: [64]
set_critic_hidden: [64]
set_target_keys: mean
warm_start_sizes:
  - [5, 50, 25.0, 10.0]
  - [5, 50, 25.0, 7.5]
  - [5, 50, 25.0, 5.0]
  - [10, 100, 35.36, 14.14]
  - [10, 100, 35.36, 7.07]
warm_start_steps: 2000
total_frames: 1310720
