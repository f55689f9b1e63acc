# Lama & di Bernardo 2024: each target belongs to its nearest herder, which drives it with
# u = -k (H - (T + delta unit(T - c_G))). A baseline of the hierarchy experiment. No learning.
defaults:
  - /controller_schema/lama@_here_
  - _self_
name: lama
gain: 8.0             # 1/s, >= 0: the proportional gain k
delta: 1.5            # m, >= 0: the offset behind the target
sensing_radius: .inf  # m, > 0: a herder only sees targets within this distance; .inf = all
rest_margin: 2.0      # m, >= 0: with no target in view, wait this far outside the goal's edge
